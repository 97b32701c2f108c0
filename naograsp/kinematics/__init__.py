"""Nao's kinematics (Pinocchio), built from scenes/nao.xml: forward kinematics, frame Jacobians,
the coupled finger joints (``model``). No simulator import."""
