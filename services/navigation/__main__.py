from fabric.service import run_service
from services.navigation.config import NavigationConfig
from services.navigation.node import NavigationService

raise SystemExit(run_service("navigation", NavigationConfig, NavigationService))
