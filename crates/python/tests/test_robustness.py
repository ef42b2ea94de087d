"""No input makes the Rust code panic (a panic would surface as pyo3's PanicException, a
BaseException), and the type stubs describe what the module exports."""

import ast
import pathlib

import numpy as np
import pytest

import triaid

STUB = pathlib.Path(triaid.__file__).with_suffix(".pyi")


def extreme_inputs(n=200, seed=7):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-6, 0.02, n))
    values = np.array([0.0, -0.0, 1e-310, -1e-310, 1e-20, 1e300, -1e300, 1.0, 9.81, 50.0])
    cases = {
        "random": [rng.normal(size=(n, 3)) * s for s in (0.1, 9.81, 40.0)],
        "extreme": [rng.choice(values, size=(n, 3)) for _ in range(3)],
        "zeros": [np.zeros((n, 3))] * 3,
        "parallel": [np.zeros((n, 3)), np.tile([0, 0, 9.81], (n, 1)), np.tile([0, 0, 40.0], (n, 1))],
        "huge rate": [np.full((n, 3), 1e6), np.tile([0, 0, 9.81], (n, 1)), np.tile([0, 20, -40.0], (n, 1))],
    }
    return t, cases


@pytest.mark.parametrize("name", triaid.VARIANTS)
def test_no_input_panics(name):
    t, cases = extreme_inputs()
    for what, (gyr, acc, mag) in cases.items():
        try:
            out = triaid.run(name, t, gyr, acc, mag)
        except ValueError:
            continue
        except BaseException as e:  # PanicException is not an Exception
            pytest.fail(f"{name} on {what}: {type(e).__name__}: {e}")
        assert out["quat"].shape == (len(t), 4)
        # Either an estimate or NaN, never half of one.
        q = out["quat"]
        assert np.all(np.isfinite(q).all(1) | np.isnan(q).all(1)), what
    for what, (_, acc, mag) in cases.items():
        for call in (
            lambda: triaid.triad(acc, mag, degenerate="skip"),
            lambda: triaid.triaid_increments(t, acc, mag, degenerate="skip", max_dt=None),
        ):
            try:
                call()
            except ValueError:
                pass
            except BaseException as e:
                pytest.fail(f"{what}: {type(e).__name__}: {e}")


def test_stubs_describe_the_exports():
    tree = ast.parse(STUB.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    assert set(triaid.__all__) <= names, set(triaid.__all__) - names
    assert (STUB.parent / "py.typed").exists()
    # Every public method and property of Filter is in the stub.
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Filter")
    stubbed = {n.name for n in cls.body if isinstance(n, ast.FunctionDef)}
    public = {n for n in dir(triaid.Filter) if not n.startswith("_")}
    assert public <= stubbed, public - stubbed
