"""hatopt: optimisation-based trajectory planning for robot arms.

The tutorial's humanoid hat-placement challenge, solved two ways on the same Pinocchio
model and judged by the same independent checks: closed-form IK + quintic interpolation
(the baseline) and direct collocation under torque, velocity and joint limits (CasADi + Ipopt).

The Python API (:mod:`hatopt.api`) is here, loaded on first use so that ``import hatopt`` stays
light: ``hatopt.load(path)``, ``hatopt.solve(problem)`` → ``Result`` (``.baseline``,
``.optimum``, ``.report``, ``.save(folder)``), ``hatopt.load_plans(folder)``.
"""

__version__ = "0.1.0"

_API = ("load", "solve", "load_plans", "Result", "PlannerResult", "SavedPlans")
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        from hatopt import api

        return getattr(api, name)
    raise AttributeError(f"module 'hatopt' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_API])
