"""The Husky's footprint as the contract knows it: the outline a world file's stops are checked
with (`schemas.world`), the one navigation, base placement and the simulator's bumper test, and
the margin both planners keep clear by default. The robot's description (`description`) builds
its chassis from the same figures (ROBOT.md: Husky A200)."""

FOOTPRINT_LENGTH = 0.9874  # m, along the base's x
FOOTPRINT_WIDTH = 0.5709  # m, along its y
FOOTPRINT_MARGIN_M = 0.10  # padding (m) around the footprint that a pose must keep clear
