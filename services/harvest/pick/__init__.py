"""The pick's motions (paper 3.3): grasp and pre-grasp poses and their joints (`grasp_pose`),
the arm's collision world with the trees' wood (`scene`), RRT-Connect with shortcutting
(`motion`) and the timing under the joint limits (`timing`)."""
