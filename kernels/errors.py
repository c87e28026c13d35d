"""The one error of a design input, shared by kernels.model and kernels.kinematics."""


class InputError(ValueError):
    """A design input that breaks a rule of the model. ``param`` is the parameter's name."""

    def __init__(self, param: str, rule: str):
        super().__init__(f"{param}: {rule}")
        self.param = param
        self.rule = rule
