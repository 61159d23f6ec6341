from fabric.service import run_service
from services.localise.config import LocaliseConfig
from services.localise.node import LocaliseService

raise SystemExit(run_service("localise", LocaliseConfig, LocaliseService))
