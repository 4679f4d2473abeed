"""The dependency set: pyproject's ranges, requirements-lock.txt and what is installed agree,
and the package declares exactly the third-party packages its code uses."""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements-lock.txt"

# Runtime dependencies that no module imports by name: the code reaches them through another package.
USED_THROUGH_ANOTHER_PACKAGE = {
    "onnx": "torch.onnx.export writes the model with it (learning/export.py)",
    "tensorboard": "torch.utils.tensorboard.SummaryWriter (learning/trainer.py)",
}
# Requirements that only a CUDA build of torch brings: the lock, made with the CPU build, leaves them
# to the GPU machine's torch.
CUDA_TORCH_ONLY_PREFIXES = ("nvidia-", "triton", "cuda-")


def _lock_pins() -> dict[str, Version]:
    pins: dict[str, Version] = {}
    for line in LOCK.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, sep, version = line.partition("==")
        assert sep and ";" not in line, f"requirements-lock.txt: {line!r} is not an exact pin NAME==VERSION"
        key = canonicalize_name(name)
        assert key not in pins, f"requirements-lock.txt pins {name} twice"
        pins[key] = Version(version)
    return pins


def _declared() -> tuple[list[Requirement], list[Requirement]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return ([Requirement(r) for r in project["dependencies"]],
            [Requirement(r) for r in project["optional-dependencies"]["test"]])


def test_every_declared_dependency_is_locked_inside_its_range():
    pins = _lock_pins()
    runtime, test = _declared()
    for req in runtime + test:
        pin = pins.get(canonicalize_name(req.name))
        assert pin is not None, f"{req.name} is declared in pyproject.toml but not pinned in requirements-lock.txt"
        assert req.specifier.contains(pin, prereleases=True), (
            f"requirements-lock.txt pins {req.name}=={pin}, outside pyproject's {req}: run scripts/update_lock.sh")
    assert "deepgait-warp" not in pins, "the lock must not pin the project itself"


def test_installed_versions_are_the_locked_ones():
    wrong = []
    for name, pin in _lock_pins().items():
        try:
            installed = Version(metadata.version(name))
        except metadata.PackageNotFoundError:
            wrong.append(f"{name}: not installed (lock: {pin})")
            continue
        if Version(installed.public) != pin:  # torch 2.13.0+cpu is the lock's 2.13.0
            wrong.append(f"{name}: {installed} installed, lock: {pin}")
    assert not wrong, ("installed packages differ from requirements-lock.txt (install with "
                       "`pip install -c requirements-lock.txt ...`, README):\n  " + "\n  ".join(wrong))


def test_the_lock_covers_everything_the_package_pulls_in():
    """Walk the installed requirement tree of deepgait-warp[test]: nothing in it floats."""
    pins = _lock_pins()
    env = default_environment()
    todo, seen, unpinned = [("deepgait-warp", {"test"})], set(), []
    while todo:
        name, extras = todo.pop()
        for text in metadata.requires(name) or []:
            req = Requirement(text)
            if req.marker is not None and not any(req.marker.evaluate({**env, "extra": e}) for e in extras | {""}):
                continue
            key = canonicalize_name(req.name)
            if key in seen:
                continue
            seen.add(key)
            if key.startswith(CUDA_TORCH_ONLY_PREFIXES):
                continue
            if key not in pins:
                unpinned.append(f"{req.name} (required by {name})")
            todo.append((key, set(req.extras)))
    assert not unpinned, "not pinned in requirements-lock.txt: " + ", ".join(sorted(unpinned))
    assert len(seen) >= 40  # the walk reached the transitive dependencies, not only the direct ones


def test_pip_finds_no_broken_requirement():
    result = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def _third_party_imports(folder: Path) -> dict[str, set[str]]:
    """Top-level module name -> files importing it (absolute imports only, stdlib and project left out)."""
    found: dict[str, set[str]] = {}
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in ("deepgait_warp", "__future__", "toy_env") \
                        and not top.startswith("test_"):
                    found.setdefault(top, set()).add(path.name)
    return found


def _distributions_providing(module: str) -> set[str]:
    """Distributions that install top-level ``module``; also those that put it under a prefix of
    their own (cmeel packages such as proxsuite live in site-packages/cmeel.prefix/...)."""
    dists = set(metadata.packages_distributions().get(module, ()))
    if not dists:
        for dist in metadata.distributions():
            for file in dist.files or ():
                parts = file.parts
                if (len(parts) >= 2 and parts[-2] == module and parts[-1] == "__init__.py") or \
                        (len(parts) >= 1 and parts[-1].split(".")[0] == module and parts[-1].endswith((".py", ".so"))
                         and "site-packages" in parts[:-1]):
                    dists.add(dist.metadata["Name"])
                    break
    return {canonicalize_name(d) for d in dists}


def _undeclared_and_used(folder: Path, declared: set[str]) -> tuple[dict[str, list[str]], set[str]]:
    """Imported modules that no declared distribution provides, and the declared distributions used."""
    undeclared, used = {}, set()
    for module, files in _third_party_imports(folder).items():
        providers = _distributions_providing(module)
        assert providers, f"{module} (imported by {sorted(files)}) belongs to no installed package"
        if providers & declared:
            used |= providers & declared
        else:
            undeclared[f"{module} ({', '.join(sorted(providers))})"] = sorted(files)
    return undeclared, used


def test_the_package_declares_what_it_imports_and_imports_what_it_declares():
    runtime, test = _declared()
    declared = {canonicalize_name(r.name) for r in runtime}
    undeclared, used = _undeclared_and_used(ROOT / "deepgait_warp", declared)
    assert not undeclared, f"imported but not declared in pyproject's dependencies: {undeclared}"
    unused = declared - used - set(USED_THROUGH_ANOTHER_PACKAGE)
    assert not unused, f"declared in pyproject's dependencies but used by no module: {sorted(unused)}"
    assert not declared & {canonicalize_name(r.name) for r in test}, "a package is both a dependency and test-only"


def test_the_tests_import_only_declared_packages():
    runtime, test = _declared()
    declared = {canonicalize_name(r.name) for r in runtime + test}
    undeclared, used = _undeclared_and_used(ROOT / "tests", declared)
    assert not undeclared, f"the tests import packages the test extra does not declare: {undeclared}"
    test_only = {canonicalize_name(r.name) for r in test}
    assert test_only <= used, f"declared in the test extra but imported by no test: {test_only - used}"
