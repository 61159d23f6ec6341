from fabric.service import run_service
from services.sim.config import SimConfig
from services.sim.node import SimService

raise SystemExit(run_service("sim", SimConfig, SimService))
