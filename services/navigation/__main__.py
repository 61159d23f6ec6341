from fabric.service import run_service
from services.navigation.config import NavigationConfig
from services.navigation.node import main

raise SystemExit(run_service("navigation", NavigationConfig, main))
