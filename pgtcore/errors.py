"""The one error that names what is wrong: `FieldError(field, message)`.

Every parameter, spec, grid and integration error is one (`pgtcore.ParameterError`,
`worker.study.SpecError`, `worker.queries.OutOfGrid`) or raises one, so a caller reads
`err.field` and `err.message` instead of parsing "field: message" text back, and the service
has one path from it to a 422 (`service/app.py`). It is a ValueError: code that catches
ValueError keeps working. Here, in pgtcore, because pgtcore imports nothing of the project
and every other layer but api imports pgtcore (api's spec errors are pydantic's, at their field)."""

from __future__ import annotations


class FieldError(ValueError):
    """`field` (a dotted path: `params.omega`, `samples.rows[3]`, `y0`) is wrong: `message`.

    `errors` lists every (field, message) found, the first being `field`'s; `location` is
    where a service finds the field (a JSON-pointer-like prefix of the 422's `loc`);
    `requirement`, where the check states one, what a valid value must be ("must be > 0"),
    without the value it got: a parameter table reads it instead of cutting the message."""

    location: tuple[str, ...] = ()

    def __init__(self, field: str, message: str, more: list[tuple[str, str]] | None = None,
                 requirement: str | None = None) -> None:
        super().__init__(f"{field}: {message}" + "".join(f"; {f}: {m}" for f, m in more or ()))
        self.field = field
        self.message = message
        self.requirement = requirement
        self.errors: list[tuple[str, str]] = [(field, message), *(more or [])]

    def __reduce__(self):  # type: ignore[override]
        # across processes (Dask workers, the render pool) with field and message, whatever
        # the subclass's constructor takes
        return _restore, (type(self), self.field, self.message, self.errors[1:], self.requirement)

    def at(self, prefix: str) -> FieldError:
        """The same errors with every field under `prefix` (`omega` -> `params.omega`)."""
        return FieldError(f"{prefix}.{self.field}", self.message, [(f"{prefix}.{f}", m) for f, m in self.errors[1:]])


def _restore(cls: type[FieldError], field: str, message: str, more: list[tuple[str, str]],
             requirement: str | None = None) -> FieldError:
    err = cls.__new__(cls)
    FieldError.__init__(err, field, message, more, requirement)
    return err


__all__ = ["FieldError"]
