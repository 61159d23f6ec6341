"""Harvest planning: the reachability map of the Indy7 on the Husky (paper section 3.4).

A library for now (the harvest service comes later): `kinematics` (batched forward kinematics
from the URDF via Pinocchio), `collision` (Pinocchio/coal self- and body-collision), `ik`
(batched inverse kinematics), `reachability` (building the map), `rmap` (the map file, queries
and the cache),
`verify` (the oracle), `plot` (Figure 11) and `map_cli` (`orchard map ...`).
"""
