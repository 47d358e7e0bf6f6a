"""The robot and its world: kinematics and dynamics (pinocchio), limits, collision geometry,
the trajectory types and the state layout every stage shares."""
