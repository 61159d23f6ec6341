from fabric.service import run_service
from services.control.config import ControlConfig
from services.control.node import ControlService

raise SystemExit(run_service("control", ControlConfig, ControlService))
