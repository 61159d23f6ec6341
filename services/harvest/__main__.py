from fabric.service import run_service
from services.harvest.config import HarvestConfig
from services.harvest.node import PRELOAD, HarvestService

raise SystemExit(run_service("harvest", HarvestConfig, HarvestService, preload=PRELOAD))
