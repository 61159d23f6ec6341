"""One pick (paper 3.3): its sequence (`sequence`), grasp and pre-grasp poses and their joints
(`grasp_pose`), the arm's collision world with the trees' wood and the world's posts and crates
(`scene`), RRT-Connect with shortcutting (`motion`), the timing under the joint limits
(`timing`), and the pick's own grasp test at a candidate station (`station_check`)."""
