from fabric.service import run_service
from services.perception.config import PerceptionConfig
from services.perception.node import PerceptionService

raise SystemExit(run_service("perception", PerceptionConfig, PerceptionService))
