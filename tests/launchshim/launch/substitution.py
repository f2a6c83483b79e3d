"""launch/substitution.py: the base class every substitution derives from."""


class Substitution:
    def perform(self, context) -> str:
        raise NotImplementedError

    def describe(self) -> str:
        return repr(self)
