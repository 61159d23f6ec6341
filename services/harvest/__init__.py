"""The harvest service for the Indy7 on the Husky (`python -m services.harvest`): the harvest
action picks the perceived fruits from where the base stands, and the station queryable plans
base poses for fruits out of reach. Its rooms follow the paper's sections.

- The service: `node` (the `HarvestService`, wiring everything below to the fabric), `config`,
  `__main__`; `fabric_arm` (the pick's arm over the fabric: the simulator's arm action and
  gripper), `robot_state` (the latest joints and base pose), `goal_run` (one goal's outcomes and
  feedback), `mission_clock` (one goal's mission time), `selection` (which fruits each system
  attempts, paper 5.4, and the views a station looks from), `markers` (what a recording shows).
- `arm/`: the arm model everything below shares: batched forward kinematics and Jacobians from
  the URDF via Pinocchio (`kinematics`), batched inverse kinematics (`ik`), self- and
  Husky-collision with Pinocchio and coal (`collision`).
- `reach/` (paper 3.4): the reachability map: the voxel grid and pose targets (`workspace`), what
  a map is built from (`config`), the indices RI, MI, HI and CRS (`indices`), the build
  (`build`), the map file and its queries (`map_file`), the stored map or a fresh build
  (`cache`), the restart oracle (`verify`) and Figure 11 (`plot`).
- `placement/` (paper 3.5-3.6): where the base should stand: the inverse reachability map
  (`irm`), candidate base poses per fruit (`candidates`), the grasp check (`grasp`), the paper's
  grouping (`grouping`), set cover and drive order (`cover`), the planner (`planner`) with its
  inputs and outputs (`fruits_and_stations`) and constants (`config`), and Figures 16-28
  (`plot`).
- `pick/` (paper 3.3): one pick: its sequence against a small `Arm` protocol (`sequence`), grasp
  and pre-grasp poses and their joints (`grasp_pose`), the arm's collision world with the trees'
  wood, posts and crates (`scene`), RRT-Connect with shortcutting (`motion`), the timing under
  the joint limits (`timing`), and the pick's own grasp test at a candidate station
  (`station_check`).

Everything but `node`, `fabric_arm` and `goal_run` is pure logic, without Zenoh. The `orchard
map` and `orchard plan` commands live with the rest of the CLI in `cli/`.
"""
