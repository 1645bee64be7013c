"""Hyper-parameter values written as Python text (``policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ELU)"``),
read without running them.

rl-zoo3 evaluates such strings with ``eval``. sgpo reads them from zoo configs, study files, ``-params`` and run
``config.yml`` files, some of which come from strangers, so every one of them is parsed here first: the Python
literals (numbers, strings, booleans, None, lists, tuples, dicts), ``dict(...)`` calls (positional mappings merged,
then keywords, later entries winning) and the torch activation classes ``nn.<Name>`` / ``th.nn.<Name>`` /
``torch.nn.<Name>`` of :data:`ACTIVATIONS`. Anything else (a call, an attribute, a name, an operator other than a
sign) is a :class:`LiteralError` naming what was found. A string that parses here evaluates under rl-zoo3's ``eval``
to the same value, so passing it on runs no code of the file's.
"""

import ast
import math
from typing import Any

from torch import nn

# The activations a config may name: torch.nn's element-wise activation modules that take no required argument.
ACTIVATIONS: dict[str, type[nn.Module]] = {
    name: getattr(nn, name)
    for name in (
        "ELU",
        "GELU",
        "Hardswish",
        "Hardtanh",
        "LeakyReLU",
        "Mish",
        "ReLU",
        "ReLU6",
        "SELU",
        "SiLU",
        "Sigmoid",
        "Softplus",
        "Tanh",
    )
}
MODULE_PREFIXES = ("nn", "th.nn", "torch.nn")
MAX_LENGTH = 100_000  # characters: a hyper-parameter string longer than this is refused unparsed


class LiteralError(ValueError):
    """A value string that is not one of the literals sgpo reads."""


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        prefix = _dotted(node.value)
        return None if prefix is None else f"{prefix}.{node.attr}"
    return None


def _value(node: ast.AST, text: str) -> Any:
    if isinstance(node, ast.Constant) and (node.value is None or isinstance(node.value, (bool, int, float, str))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _value(node.operand, text)
        if isinstance(operand, bool) or not isinstance(operand, (int, float)):
            raise LiteralError(f"{text!r}: a sign applies to numbers only")
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.List):
        return [_value(element, text) for element in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_value(element, text) for element in node.elts)
    if isinstance(node, ast.Dict):
        if any(key is None for key in node.keys):
            raise LiteralError(f"{text!r}: '**' unpacking is not read")
        return {_key(key, text): _value(value, text) for key, value in zip(node.keys, node.values) if key is not None}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        merged: dict[Any, Any] = {}
        for argument in node.args:
            mapping = _value(argument, text)
            if not isinstance(mapping, dict):
                raise LiteralError(f"{text!r}: dict() takes mappings and keywords, got {type(mapping).__name__}")
            merged.update(mapping)
        for keyword in node.keywords:
            if keyword.arg is None:
                raise LiteralError(f"{text!r}: '**' unpacking is not read")
            merged[keyword.arg] = _value(keyword.value, text)
        return merged
    dotted = _dotted(node)
    if dotted is not None:
        prefix, _, name = dotted.rpartition(".")
        if prefix in MODULE_PREFIXES and name in ACTIVATIONS:
            return ACTIVATIONS[name]
        raise LiteralError(
            f"{text!r}: {dotted!r} is not a value sgpo reads (activations: nn.<Name> for {sorted(ACTIVATIONS)})"
        )
    raise LiteralError(
        f"{text!r}: {type(node).__name__} expressions are not read (literals, dict(...) and nn.<Activation> only)"
    )


def _key(node: ast.AST, text: str) -> Any:
    key = _value(node, text)
    if isinstance(key, (list, dict)):
        raise LiteralError(f"{text!r}: a dict key must be a number or string")
    return key


def parse_literal(text: str) -> Any:
    """The value that ``text`` writes (see the module docstring), or a LiteralError; runs no code."""
    if not isinstance(text, str):
        raise LiteralError(f"expected a string to parse, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise LiteralError(f"a value string of {len(text)} characters (at most {MAX_LENGTH})")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise LiteralError(f"{text!r} does not parse ({error.msg})") from None
    except (ValueError, RecursionError, MemoryError):
        raise LiteralError(f"{text!r} does not parse") from None
    try:
        return _value(tree.body, text)
    except RecursionError:
        raise LiteralError(f"{text!r} is nested too deeply") from None


def finite_numbers(value: Any) -> bool:
    """Every float inside ``value`` (lists, tuples, dict values) is finite."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, (list, tuple)):
        return all(finite_numbers(element) for element in value)
    if isinstance(value, dict):
        return all(finite_numbers(element) for element in value.values())
    return True


def render_literal(value: Any) -> str:
    """Python text for a parsed value (activation classes as ``nn.<Name>``): ``parse_literal(render_literal(v)) == v``."""
    if isinstance(value, type) and value in ACTIVATIONS.values():
        return f"nn.{value.__name__}"
    if isinstance(value, dict):
        if all(isinstance(key, str) and key.isidentifier() for key in value):
            return "dict(" + ", ".join(f"{key}={render_literal(element)}" for key, element in value.items()) + ")"
        return "{" + ", ".join(f"{render_literal(key)}: {render_literal(element)}" for key, element in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(render_literal(element) for element in value) + "]"
    if isinstance(value, tuple):
        return "(" + "".join(f"{render_literal(element)}, " for element in value).rstrip() + ")"
    return repr(value)


def plain_data(value: Any) -> Any:
    """``value`` with every tuple a list and every container a new one: YAML that ``yaml.dump`` writes without Python
    tags or aliases (rl-zoo3 evaluates ``--env-kwargs`` text, and equal tuple constants of one expression are one
    object, which ``yaml.dump`` writes as an alias: files sgpo then refuses to read)."""
    if isinstance(value, dict):
        return {key: plain_data(element) for key, element in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_data(element) for element in value]
    return value


class NoAliases:
    """A YAML loader mixin that refuses aliases (``*name``): a file of nested aliases (a "billion laughs") expands to
    gigabytes when its values are rendered, and no file sgpo reads from others needs one."""

    def compose_node(self, parent, index):
        import yaml

        if self.check_event(yaml.AliasEvent):  # a method of the yaml loader it is mixed into
            mark = self.peek_event().start_mark
            raise yaml.composer.ComposerError(None, None, "YAML aliases (*name) are not read in this file", mark)
        return super().compose_node(parent, index)
