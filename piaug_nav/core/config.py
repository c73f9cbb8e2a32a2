"""Typed configuration: frozen dataclasses are the one place where defaults live.

A config dataclass flattens to ROS parameter names (``group.field``), so a node declares its
parameters from the dataclass (``piaug_nav.ros.params.declare_config``) and an offline tool
reads the same ``params/*.yaml`` file (``node: ros__parameters: {...}``) with
:func:`load_config`. ROS parameters cannot be None, so configs use sentinels
(``0.0 = derive``, ``''`` = unset) instead.
"""

import dataclasses
import difflib
import math
import pathlib
import typing
from typing import Any, Dict, Mapping, Type, TypeVar

import yaml

from piaug_nav.core.errors import ConfigError

C = TypeVar('C')
SCALARS = (bool, int, float, str)
# A str field that also takes a number (kept as its repr): ``'auto'`` or a value, e.g.
# ``conventions.heading_offset``; nodes declare it with dynamic typing.
AutoNumber = typing.NewType('AutoNumber', str)


def _field_types(cls: type) -> Dict[str, Any]:
    return typing.get_type_hints(cls)


def flatten(config: Any, prefix: str = '') -> Dict[str, Any]:
    """Return {dotted name: value} for every leaf field; tuples become lists."""
    out: Dict[str, Any] = {}
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        name = prefix + field.name
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = list(value) if isinstance(value, tuple) else value
    return out


def leaf_types(cls: type, prefix: str = '') -> Dict[str, Any]:
    """Return {dotted name: annotated type} for every leaf field of a config class."""
    out: Dict[str, Any] = {}
    for name, tp in _field_types(cls).items():
        if dataclasses.is_dataclass(tp):
            out.update(leaf_types(tp, prefix + name + '.'))
        else:
            out[prefix + name] = tp
    return out


def _coerce(name: str, tp: Any, value: Any) -> Any:
    """Convert a YAML/ROS value to the field's annotated type or raise ConfigError."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'parameter {name!r} must be a list, got {value!r}')
        args = typing.get_args(tp)
        item = args[0] if args else Any
        if len(args) == 2 and args[1] is Ellipsis or len(args) == 1:
            return tuple(_coerce(name, item, v) for v in value)
        if len(value) != len(args):
            raise ConfigError(f'parameter {name!r} needs {len(args)} values, got {len(value)}')
        return tuple(_coerce(name, a, v) for a, v in zip(args, value))
    if tp is Any:
        return value
    if (tp is float or tp is AutoNumber) and isinstance(value, float) \
            and not math.isfinite(value):  # no parameter has a meaning for NaN or infinity
        raise ConfigError(f'parameter {name!r} must be a finite number, got {value!r}')
    if tp is AutoNumber:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return repr(float(value))
        if isinstance(value, str):
            return value
        raise ConfigError(f'parameter {name!r} must be auto or a number, got {value!r}')
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if tp in SCALARS and isinstance(value, tp) and not (tp is int and isinstance(value, bool)):
        return value
    raise ConfigError(f'parameter {name!r} must be {tp.__name__}, got {value!r}')


def build(cls: Type[C], values: Mapping[str, Any], prefix: str = '') -> C:
    """Rebuild a config from flat {dotted name: value}; missing names keep their defaults."""
    kwargs = {}
    for name, tp in _field_types(cls).items():
        full = prefix + name
        if dataclasses.is_dataclass(tp):
            kwargs[name] = build(tp, values, full + '.')
        elif full in values:
            kwargs[name] = _coerce(full, tp, values[full])
    try:
        config = cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f'invalid {cls.__name__}: {exc}') from None
    return config


def _flatten_mapping(data: Mapping[str, Any], prefix: str = '') -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            out.update(_flatten_mapping(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def _yaml_problem(exc: Exception) -> str:
    """Return one line saying where (line, column) and what is wrong with a YAML text."""
    where = ''
    if isinstance(exc, yaml.MarkedYAMLError):
        problem = exc.problem or exc.context or 'syntax error'
        mark = exc.problem_mark or exc.context_mark
        if mark is not None:
            where = f' at line {mark.line + 1}, column {mark.column + 1}'
    elif isinstance(exc, yaml.reader.ReaderError):
        problem = 'a character that YAML does not allow'
        where = f' at character {exc.position + 1}'
    elif isinstance(exc, RecursionError):
        problem = 'nested too deeply'
    else:  # a scalar that the YAML loader cannot convert (e.g. the date 2001-13-45)
        problem = str(exc) or type(exc).__name__
    return f'{where}: ' + ' '.join(str(problem).split())


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml's safe loader, except that a key given twice in one mapping is an error.

    PyYAML keeps the last value without a word, so a file that says ``x`` twice would be
    read as its author did not mean (outside audit 2026-12-25, a waypoint file).
    """

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key: the base class says so
                    break
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        None, None, f'key {key!r} given twice', key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep)


def read_yaml(path: typing.Union[str, pathlib.Path], what: str = 'parameter file',
              error: Type[Exception] = ConfigError) -> Any:
    """Return the data of a YAML file; raise ``error`` (one line naming the file) if bad.

    :param what: the kind of file, for the message (``parameter file``, ``waypoint file``)
    """
    path = pathlib.Path(path)
    if path.is_dir():
        raise error(f'{what} {path} is a directory, not a file')
    if path.exists() and not path.is_file():  # a FIFO would block the read
        raise error(f'{what} {path} is not a regular file')
    try:
        text = path.read_bytes().decode('utf-8')
    except OSError as exc:
        raise error(f'cannot read {what} {path}: {exc.strerror or exc}') from None
    except UnicodeDecodeError:
        raise error(f'{what} {path} is not a UTF-8 text file') from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except (yaml.YAMLError, ValueError, TypeError, RecursionError) as exc:
        raise error(f'{what} {path} is not valid YAML{_yaml_problem(exc)}') from None


def _sections(path: pathlib.Path, node: str):
    """Return (the ``/**`` parameters, the node's own or None) of a params file, flat."""
    data = read_yaml(path) or {}
    found = []
    for key in ((node, '/' + node), ('/**',)):
        sections = [data.get(k) if isinstance(data, dict) else None for k in key]
        found.append(next((_flatten_mapping(sec['ros__parameters']) for sec in sections
                           if isinstance(sec, dict)
                           and isinstance(sec.get('ros__parameters'), dict)), None))
    return found[1] or {}, found[0]


def read_params(path: typing.Union[str, pathlib.Path], node: str,
                missing_ok: bool = False) -> Dict[str, Any]:
    """Read the flat parameters of ``node`` from a ROS 2 parameter YAML file.

    As ROS does, the ``/**`` section applies to every node and the node's own section
    overrides it. A file without either is an error, or empty with ``missing_ok``.
    """
    path = pathlib.Path(path)
    wild, own = _sections(path, node)
    if own is None and not wild and not missing_ok:
        raise ConfigError(f'parameter file {path} has no "{node}: ros__parameters:" section')
    return {**wild, **(own or {})}


def _ros_owned(name: str) -> bool:
    """Parameters that rclpy itself owns and a config dataclass never declares."""
    return name in ('use_sim_time', 'start_type_description_service') \
        or name.startswith('qos_overrides.')


def load_config(path: typing.Union[str, pathlib.Path, typing.Sequence[pathlib.Path]],
                node: str, cls: Type[C]) -> C:
    """Load the ``cls`` config of ``node`` from a params file; unknown names are an error.

    Several files: later ones override earlier ones, as several ``--params-file`` do; the
    first must have the section (or a ``/**`` one), a later one may lack it. Names of a
    ``/**`` section that ``cls`` lacks are ignored (they are other nodes'), as in ROS.
    """
    files = [path] if isinstance(path, (str, pathlib.Path)) else list(path)
    values: Dict[str, Any] = {}
    known = set(leaf_types(cls))
    for i, one in enumerate(files):
        wild, own = _sections(pathlib.Path(one), node)
        if own is None and not wild and i == 0:
            raise ConfigError(f'parameter file {one} has no "{node}: ros__parameters:" '
                              'section')
        own = {k: v for k, v in (own or {}).items() if not _ros_owned(k)}
        unknown = sorted(set(own) - known)
        groups = [k for k in unknown if any(name.startswith(k + '.') for name in known)]
        if groups:  # 'vehicle: 3' where vehicle.* are the parameters
            raise ConfigError(f'{one}: {", ".join(groups)} of {node} is a group of parameters '
                              f'({groups[0]}.*), not a value')
        if unknown:
            raise ConfigError(f'{one}: unknown parameter(s) for {node}: {", ".join(unknown)}')
        # a ``/**`` section is for every node: names this node does not have are not its own
        values.update({k: v for k, v in wild.items() if k in known})
        values.update(own)
    return build(cls, values)


def ros_arguments(argv: typing.Sequence[str], node: str = '') -> typing.Tuple[
        typing.List[str], typing.Set[str]]:
    """Return (the ``--params-file`` paths in order, the ``-p`` names) of a node's arguments.

    A ``-p`` rule may name its node (``-p mppi_node:mppi.num_samples:=64``, rcl's
    ``node:name:=value``): a rule for ``node`` (its name or a namespaced one ending in it)
    gives its name; one for another node, or with a wildcard, is not this node's to check.
    """
    files: typing.List[str] = []
    names: typing.Set[str] = set()
    inside, tokens = False, list(argv)
    for i, token in enumerate(tokens):
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif inside and i + 1 < len(tokens):
            if token == '--params-file':
                files.append(tokens[i + 1])
            elif token in ('-p', '--param'):
                target, _, name = tokens[i + 1].partition(':=')[0].rpartition(':')
                if not target or target in (node, '/' + node) or (
                        target.endswith('/' + node) and '*' not in target):
                    names.add(name)
    return files, names


def _kind(value) -> str:
    """Return the ROS parameter type a YAML value becomes (bool first: a bool is an int)."""
    if isinstance(value, (list, tuple)):
        return 'array of ' + (_kind(value[0]) if value else 'nothing')
    for tp, name in ((bool, 'bool'), (int, 'integer'), (float, 'double'), (str, 'string')):
        if isinstance(value, tp):
            return name
    return type(value).__name__


def check_ros_arguments(node: str, declared: typing.Set[str],
                        in_force: typing.Callable[[str], Any],
                        argv: typing.Sequence[str]) -> None:
    """Raise ConfigError for what rcl takes from a node's arguments without a word.

    - a name of the node's own section of a ``--params-file``, or of a ``-p``, that the node
      does not declare (a typo: rcl ignores it and the default stays); names of a ``/**``
      section are every node's and are not checked, as in ``load_config``;
    - a parameter that a later ``--params-file`` gives with another type than an earlier one:
      rcl keeps the earlier value and drops the later without a word (seen with Jazzy's rcl,
      outside audit of 2026-12-24). ``in_force(name)`` is the value the node has.
    """
    files, cli = ros_arguments(argv, node)
    own_names = set(cli)
    seen: Dict[str, typing.List[typing.Tuple[str, Any]]] = {}
    for path in files:
        wild, own = _sections(pathlib.Path(path), node)
        own_names |= set(own or {})
        for name, value in {**wild, **(own or {})}.items():
            seen.setdefault(name, []).append((path, value))
    unknown = sorted(n for n in own_names if n not in declared and not _ros_owned(n))
    if unknown:
        groups = [n for n in unknown if any(d.startswith(n + '.') for d in declared)]
        if groups:
            raise ConfigError(f'{groups[0]} of {node} is a group of parameters '
                              f'({groups[0]}.*), not a value')
        close = difflib.get_close_matches(unknown[0], sorted(declared), n=1)
        hint = f' (did you mean {close[0]}?)' if close else ''
        raise ConfigError(f'unknown parameter(s) for {node}: {", ".join(unknown)}{hint}')
    for name, values in seen.items():
        if name in cli or name not in declared or len({_kind(v) for _, v in values}) < 2:
            continue
        path, last = values[-1]
        value = in_force(name)
        # 1 and 1.0 are one number (a double parameter takes either); True is not 1
        if value == last and isinstance(value, bool) == isinstance(last, bool):
            continue
        raise ConfigError(f'parameter {name} of {node}: {path} gives {last!r} ({_kind(last)}) '
                          f"after an earlier file's {value!r} ({_kind(value)}), and rcl keeps "
                          'the earlier value when a later file changes the type: give it the '
                          'same type in every file')
