"""The layers import in one direction: the library (sgpo_sb3's common, genpo, steer) never imports the envs, the zoo
layer or the command line; sgpo_envs uses only the library; nothing imports the command line."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = [
    *(ROOT / "sgpo_sb3" / part for part in ("common", "genpo", "steer")),
    ROOT / "sgpo_sb3" / "__init__.py",
    ROOT / "sgpo_sb3" / "version.py",
]


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports, at its top or inside functions (``from a.b import c`` counts as ``a.b`` and ``a.b.c``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def python_files(*places: Path) -> list[Path]:
    return sorted(file for place in places for file in ([place] if place.is_file() else place.rglob("*.py")))


def violations(files: list[Path], forbidden: tuple[str, ...]) -> list[str]:
    return [
        f"{file.relative_to(ROOT)} imports {module}"
        for file in files
        for module in sorted(imported_modules(file))
        if any(module == prefix or module.startswith(prefix + ".") for prefix in forbidden)
    ]


def test_the_library_imports_neither_the_envs_nor_the_zoo_nor_the_command_line():
    assert violations(python_files(*LIBRARY), ("sgpo_envs", "sgpo_sb3.zoo", "sgpo_sb3.cli", "rl_zoo3")) == []


def test_the_envs_use_only_the_library():
    files = python_files(ROOT / "sgpo_envs")
    assert violations(files, ("sgpo_sb3.zoo", "sgpo_sb3.cli", "sgpo_sb3.commands", "rl_zoo3")) == []
    roots = [
        f"{file.relative_to(ROOT)}" for file in files if "sgpo_sb3" in {m for m in imported_modules(file) if "." not in m}
    ]
    assert roots == [], "sgpo_envs imports the package root sgpo_sb3 (import its modules instead)"


def test_nothing_imports_the_command_line():
    """The commands are the command line's: only ``cli.py`` and the commands themselves import them."""
    command_line = [ROOT / "sgpo_sb3" / "cli.py", *python_files(ROOT / "sgpo_sb3" / "commands")]
    files = [file for file in python_files(ROOT / "sgpo_sb3", ROOT / "sgpo_envs") if file not in command_line]
    assert violations(files, ("sgpo_sb3.cli", "sgpo_sb3.commands")) == []


@pytest.mark.parametrize(
    "module, absent",
    [
        ("sgpo_envs", ("sgpo_sb3", "torch", "stable_baselines3", "rl_zoo3")),
        ("sgpo_envs.latent_steer", ("sgpo_sb3.zoo", "sgpo_sb3.cli", "sgpo_sb3.commands", "rl_zoo3")),
        ("sgpo_sb3", ("sgpo_envs", "sgpo_sb3.zoo", "sgpo_sb3.commands", "rl_zoo3")),
    ],
)
def test_importing_a_layer_loads_nothing_above_it(module, absent):
    roots = "('sgpo_sb3', 'sgpo_envs', 'rl_zoo3', 'torch', 'stable_baselines3')"
    code = f"import sys, {module}; print(sorted(m for m in sys.modules if m.split('.')[0] in {roots}))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert not [name for name in absent if f"'{name}'" in loaded or f"'{name}." in loaded], loaded


def import_graph() -> dict[str, set[str]]:
    """Each module of sgpo_sb3 and sgpo_envs -> the project modules it imports (at its top or inside functions)."""
    modules = {}
    for file in python_files(ROOT / "sgpo_sb3", ROOT / "sgpo_envs"):
        parts = file.relative_to(ROOT).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = file
    return {name: {m for m in imported_modules(file) if m in modules and m != name} for name, file in modules.items()}


def test_no_import_circle():
    """No module reaches itself through the imports of others: each depends on the ones below it only."""
    graph = import_graph()
    circles, state = [], {}

    def visit(module: str, path: list[str]) -> None:
        state[module] = "open"
        for imported in sorted(graph[module]):
            if state.get(imported) == "open":
                circles.append(" -> ".join([*path[path.index(imported) :], imported]))
            elif imported not in state:
                visit(imported, [*path, imported])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_the_tasks_import_only_mujoco_numpy_gymnasium():
    """A robot task is MuJoCo, NumPy and Gymnasium (and the standard library): no learning library, no other package."""
    allowed = {"mujoco", "numpy", "gymnasium", *sys.stdlib_module_names}
    foreign = [
        f"{file.relative_to(ROOT)} imports {module}"
        for file in python_files(ROOT / "sgpo_envs" / "tasks")
        for module in sorted(imported_modules(file))
        if module.split(".")[0] not in allowed and not module.startswith("sgpo_envs.tasks")
    ]
    assert foreign == []


def test_importing_a_task_loads_no_torch_and_no_stable_baselines3():
    code = "import sys, sgpo_envs.tasks.legged_velocity; print(sorted(m.split('.')[0] for m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "'torch'" not in loaded and "'stable_baselines3'" not in loaded and "'sgpo_sb3'" not in loaded, loaded


def test_the_envs_package_names_load_on_first_use():
    import sgpo_envs
    from sgpo_envs.latent_steer import LatentSteerWrapper

    assert sgpo_envs.LatentSteerWrapper is LatentSteerWrapper
    assert set(sgpo_envs.__all__) <= set(dir(sgpo_envs))
    with pytest.raises(AttributeError, match="no attribute 'Nothing'"):
        sgpo_envs.Nothing  # noqa: B018
