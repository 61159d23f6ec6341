"""Harvest planning for the Indy7 on the Husky, in rooms that follow the paper's sections.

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
  inputs and outputs (`plan`) and constants (`config`), and Figures 16-28 (`plot`).

No process runs this yet: the harvest service (`node.py`, `config.py`, `__main__.py`) and `pick/`
(grasp approach and joint-space motion planning, paper 3.3) come with the harvesting issue.
The `orchard map` and `orchard plan` commands live with the rest of the CLI in
`cli/`.
"""
