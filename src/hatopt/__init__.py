"""hatopt: optimisation-based trajectory planning for robot arms.

The tutorial's humanoid hat-placement challenge, solved two ways on the same Pinocchio
model and judged by the same independent checks: closed-form IK + quintic interpolation
(the baseline) and direct collocation under torque, velocity and joint limits (CasADi + Ipopt).
"""

__version__ = "0.1.0"
