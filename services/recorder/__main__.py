from fabric.service import run_service
from services.recorder.config import RecorderConfig
from services.recorder.node import RecorderService

raise SystemExit(run_service("recorder", RecorderConfig, RecorderService))
