"""Spec loading and validation (spikecert.spec.loader): every error path names the file,
the path inside the spec, what was found and what was expected."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spikecert.errors import SpecError
from spikecert.model import LTIController, ObserverController
from spikecert.spec import load_spec, load_spec_data

# A small valid spec: x' = x + u, y = x (+ a second, plain sensor when needed).
EXAMPLES_DIR = Path(__file__).resolve().parents[2] / "examples"

BASE = """\
version = 1
name = "base"

[parameters]
k = 3
l = 10

[plant]
A = [[1]]
B = [[1]]
C = [[1]]

[encoder]
threshold = 0.01

[decoder]
A = [["-l"]]
B = [["l"]]
C = [[1]]

[controller]
type = "lti"
D = [["-k"]]
"""


def base() -> dict:
    return tomllib.loads(BASE)


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def write_data(tmp_path: Path, data: dict, name: str = "spec.json") -> Path:
    return write(tmp_path, json.dumps(data), name)


def raises_at(tmp_path: Path, data: dict, path: str, match: str) -> SpecError:
    """Load ``data`` from a JSON file and require a SpecError naming file and path."""
    file = write_data(tmp_path, data)
    with pytest.raises(SpecError, match=match) as info:
        load_spec(file)
    err = info.value
    assert err.file == str(file)
    assert err.path == path, str(err)
    assert str(err).startswith(f"{file}: {path}: "), str(err)
    return err


# --------------------------------------------------------------------------- files


def test_base_spec_loads(tmp_path):
    study = load_spec(write(tmp_path, BASE))
    loop = study.loops[0]
    assert study.name == "base"
    assert study.deltas == (0.01,)
    np.testing.assert_array_equal(loop.decoder.A, [[-10.0]])
    np.testing.assert_array_equal(loop.controller.D, [[-3.0]])
    assert isinstance(loop.controller, LTIController)
    assert len(study.sha256) == 64


def test_missing_file(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(SpecError, match="cannot be read") as info:
        load_spec(missing)
    assert info.value.file == str(missing)


def test_malformed_toml_names_file_and_line(tmp_path):
    file = write(tmp_path, BASE.replace("A = [[1]]", "A = [[1]", 1))
    with pytest.raises(SpecError, match=r"is not valid TOML: .*\(at line (9|10), column \d+\)") as info:
        load_spec(file)
    assert str(info.value).startswith(f"{file}: ")


def test_not_utf8(tmp_path):
    file = tmp_path / "spec.toml"
    file.write_bytes(b"version = 1\nname = \"\xff\"\n")
    with pytest.raises(SpecError, match="is not UTF-8"):
        load_spec(file)


def test_malformed_json_names_file_line_and_column(tmp_path):
    file = write(tmp_path, '{"version": 1,\n "plant": }', "spec.json")
    with pytest.raises(SpecError, match=r"is not valid JSON: .* at line 2 column \d+") as info:
        load_spec(file)
    assert str(info.value).startswith(f"{file}: ")


def test_json_spec_is_accepted_and_equals_toml(tmp_path):
    toml_study = load_spec(write(tmp_path, BASE))
    json_study = load_spec(write_data(tmp_path, base()))
    for a, b in zip(toml_study.loops, json_study.loops):
        np.testing.assert_array_equal(a.plant.A, b.plant.A)
        np.testing.assert_array_equal(a.decoder.B, b.decoder.B)
        np.testing.assert_array_equal(a.controller.D, b.controller.D)
    assert json_study.deltas == toml_study.deltas
    assert json_study.sha256 != toml_study.sha256  # hash of the file bytes


def test_json_top_level_must_be_a_table(tmp_path):
    file = write(tmp_path, "[1, 2]", "spec.json")
    with pytest.raises(SpecError, match="top level is not a table") as info:
        load_spec(file)
    assert info.value.file == str(file)


# --------------------------------------------------------------------------- versions and keys


def test_missing_version(tmp_path):
    data = base()
    del data["version"]
    raises_at(tmp_path, data, "version", r"is missing; expected one of \[1, 2\]")


@pytest.mark.parametrize("version", [3, 0, 1.5, "1", True, [1], {"v": 1}])
def test_unsupported_version(tmp_path, version):
    data = base()
    data["version"] = version
    raises_at(tmp_path, data, "version", "is not a supported spec version")


def test_version_one_as_float_is_accepted():
    data = base()
    data["version"] = 1.0
    assert load_spec_data(data).loops


def test_unknown_top_level_key_with_hint(tmp_path):
    data = base()
    data["contoller"] = data.pop("controller")
    err = raises_at(tmp_path, data, "contoller", r"is not a known key \(did you mean 'controller'\?\)")
    assert "expected one of" in str(err)


def test_unknown_nested_key_with_hint(tmp_path):
    data = base()
    data["plant"]["Bb"] = [[1]]
    raises_at(tmp_path, data, "plant.Bb", r"is not a known key \(did you mean 'B'\?\)")


def test_unknown_key_deep_in_nonlinearity(tmp_path):
    data = base()
    data["plant"]["nonlinearity"] = {"G": [[1]], "H": [[1]], "phi": ["sin(z)"], "lipschitz": [1],
                                     "regoin": [[0, 1]]}
    raises_at(tmp_path, data, "plant.nonlinearity.regoin", r"did you mean 'region'")


def test_unknown_key_in_grid_axis(tmp_path):
    data = base()
    data["simulation"] = {"grid": [{"start": 0, "stop": 1, "nun": 3}]}
    raises_at(tmp_path, data, "simulation.grid[0].nun", r"did you mean 'num'")


def test_unknown_key_without_close_match_has_no_hint(tmp_path):
    data = base()
    data["decoder"]["zzzzzz"] = 1
    err = raises_at(tmp_path, data, "decoder.zzzzzz", "is not a known key")
    assert "did you mean" not in str(err)


@pytest.mark.parametrize("section", ["plant", "decoder", "encoder", "controller"])
def test_missing_required_section(tmp_path, section):
    data = base()
    del data[section]
    raises_at(tmp_path, data, section, f"is missing; expected a \\[{section}\\] table")


def test_section_that_is_not_a_table(tmp_path):
    data = base()
    data["plant"] = 5
    raises_at(tmp_path, data, "plant", "is not a table")


def test_nonlinearity_that_is_not_a_table_is_located_in_plant(tmp_path):
    data = base()
    data["plant"]["nonlinearity"] = 5
    raises_at(tmp_path, data, "plant.nonlinearity", "is not a table")


# --------------------------------------------------------------------------- shapes


def test_entry_path_in_a_nested_list(tmp_path):
    data = base()
    data["plant"]["A"] = [[0, 1, 0], [0, 0, "q"], [0, 0, 0]]
    data["plant"]["B"] = [[0], [0], [1]]
    data["plant"]["C"] = [[1, 0, 0]]
    raises_at(tmp_path, data, "plant.A[1][2]", "unknown name 'q'")


def test_plant_b_rows(tmp_path):
    data = base()
    data["plant"]["B"] = [[1], [0]]
    raises_at(tmp_path, data, "plant.B", r"is 2x1; expected shape 1x\*")


def test_plant_a_not_square(tmp_path):
    data = base()
    data["plant"]["A"] = [[1, 0]]
    raises_at(tmp_path, data, "plant.A", "is 1x2; expected a square matrix")


def test_plant_c_columns(tmp_path):
    data = base()
    data["plant"]["C"] = [[1, 0]]
    raises_at(tmp_path, data, "plant.C", r"is 1x2; expected shape \*x1")


def test_ragged_rows(tmp_path):
    data = base()
    data["plant"]["A"] = [[1, 0], [0]]
    raises_at(tmp_path, data, "plant.A", r"has rows of lengths \[1, 2\]")


def test_flat_list_is_not_a_matrix(tmp_path):
    data = base()
    data["plant"]["B"] = [1]
    raises_at(tmp_path, data, "plant.B", r"is a flat list .*a column is \[\[1\], \[2\]\]")


def test_decoder_b_columns_must_match_n_y(tmp_path):
    data = base()
    data["decoder"]["B"] = [["l", 1]]
    raises_at(tmp_path, data, "decoder.B", r"is 1x2; expected 1x1 \(n_f x n_y\)")


def test_decoder_c_columns(tmp_path):
    data = base()
    data["decoder"]["C"] = "eye(2)"
    raises_at(tmp_path, data, "decoder.C", r"is 2x2; expected shape \*x1")


def test_controller_d_shape_against_n_u_and_n_yhat(tmp_path):
    data = base()
    data["controller"]["D"] = [[1, 2]]
    raises_at(tmp_path, data, "controller.D", r"is 1x2; expected n_u x n_yhat = 1x1")


def test_controller_b_shape(tmp_path):
    data = base()
    data["controller"].update(A=[[-1, 0], [0, -1]], B=[[1]], C=[[1, 1]])
    raises_at(tmp_path, data, "controller.B", r"is 1x1; expected shape 2x1")


def _nonlinear(G, H, phi=("sin(z)",), lipschitz=(1,)) -> dict:
    data = base()
    data["plant"].update(A="-eye(2)", B=[[0], [1]], C=[[1, 0]])
    data["plant"]["nonlinearity"] = {"G": G, "H": H, "phi": list(phi), "lipschitz": list(lipschitz)}
    return data


def test_nonlinearity_loads(tmp_path):
    study = load_spec(write_data(tmp_path, _nonlinear([[0], [1]], [[1, 0]], ["-0.5*sin(z + 1)"], [0.5])))
    nl = study.loops[0].plant.nonlinearity
    assert nl.m == 1
    assert nl.phi[0].evaluate({"z": 0.0}) == pytest.approx(-0.5 * math.sin(1.0), rel=1e-15)
    np.testing.assert_array_equal(nl.offset, [0.0, 0.0])


def test_nonlinearity_g_shape(tmp_path):
    raises_at(tmp_path, _nonlinear([[0], [1], [0]], [[1, 0]]), "plant.nonlinearity.G", "is 3x1; expected 2x1")


def test_nonlinearity_h_shape(tmp_path):
    raises_at(tmp_path, _nonlinear([[0], [1]], [[1, 0, 0]]), "plant.nonlinearity.H", "is 1x3; expected 1x2")


def test_nonlinearity_lipschitz_length(tmp_path):
    raises_at(tmp_path, _nonlinear([[0], [1]], [[1, 0]], lipschitz=[1, 2]), "plant.nonlinearity.lipschitz",
              "has length 2; expected length 1")


def test_nonlinearity_phi_uses_only_z(tmp_path):
    raises_at(tmp_path, _nonlinear([[0], [1]], [[1, 0]], phi=["sin(x1)"]), "plant.nonlinearity.phi[0]",
              "unknown name 'x1'")


def test_nonlinearity_region_rows(tmp_path):
    data = _nonlinear([[0], [1]], [[1, 0]])
    data["plant"]["nonlinearity"]["region"] = [[1, 0]]
    raises_at(tmp_path, data, "plant.nonlinearity.region", "lo < hi")


# --------------------------------------------------------------------------- expressions


def test_unknown_name_lists_the_allowed_ones(tmp_path):
    data = base()
    data["decoder"]["A"] = [["-lam"]]
    err = raises_at(tmp_path, data, "decoder.A[0][0]", "unknown name 'lam'")
    assert "allowed names are e, k, l, pi" in str(err)


@pytest.mark.parametrize("text, match", [
    ("__import__('os').system('x')", "calls of anything but a function name are not allowed"),
    ("__import__('os')", "call of '__import__' is not allowed"),
    ("exec('1')", "call of 'exec' is not allowed"),
    ("k.real", r"attributes \(x.y\) are not allowed"),
    ("k.__class__", r"attributes \(x.y\) are not allowed"),
    ("[1][0]", "subscripts are not allowed"),
    ("(lambda: 1)()", "calls of anything but a function name"),
    ("k if k else 1", "conditional expressions are not allowed"),
    ("'a'", "str literals are not allowed"),
    ("k % 2", "operator '%' is not allowed"),
    ("1j", "complex numbers are not allowed"),
    ("sin(1, 2)", r"sin\(\) takes exactly one argument"),
])
def test_unsafe_or_unsupported_expressions(tmp_path, text, match):
    data = base()
    data["plant"]["A"] = [[text]]
    raises_at(tmp_path, data, "plant.A[0][0]", match)


@pytest.mark.parametrize("text, match", [
    ("__import__('os').system('x')", "calls of anything but a function name are not allowed"),
    ("eye(2).T", r"attributes \(x.y\) are not allowed"),
    ("eye(2)[0]", "subscripts are not allowed"),
    ("open('x')", "call of 'open' is not allowed"),
])
def test_unsafe_matrix_texts(tmp_path, text, match):
    data = base()
    data["decoder"]["A"] = text
    raises_at(tmp_path, data, "decoder.A", match)


def test_expression_entries_use_parameters():
    data = base()
    data["parameters"].update(a=0.1, x1s="3*pi/2", u="a*sin(x1s)")
    data["plant"]["A"] = [["u"]]
    study = load_spec_data(data)
    assert study.loops[0].plant.A[0, 0] == pytest.approx(0.1 * math.sin(1.5 * math.pi), rel=1e-15)
    assert study.resolved["parameters"]["u"] == pytest.approx(-0.1, rel=1e-15)


def test_non_finite_entry(tmp_path):
    data = base()
    data["plant"]["A"] = [["1/0"]]
    raises_at(tmp_path, data, "plant.A[0][0]", "evaluates to a non-finite number")


def test_boolean_entry(tmp_path):
    data = base()
    data["plant"]["A"] = [[True]]
    raises_at(tmp_path, data, "plant.A[0][0]", "is not a number or an expression")


# --------------------------------------------------------------------------- parameters


def test_parameters_in_any_order():
    data = base()
    data["parameters"] = {"c": "b + 1", "b": "a * 2", "a": 1.5, "k": 3, "l": 10}
    assert load_spec_data(data).resolved["parameters"] == {"c": 4.0, "b": 3.0, "a": 1.5, "k": 3.0, "l": 10.0}


def test_parameter_cycle(tmp_path):
    data = base()
    data["parameters"].update(p="q + 1", q="2*p")
    err = raises_at(tmp_path, data, "parameters.p", "parameters depend on each other in a cycle")
    assert err.found == ["p", "q"]


def test_parameter_self_reference(tmp_path):
    data = base()
    data["parameters"]["p"] = "p + 1"
    raises_at(tmp_path, data, "parameters.p", "cycle")


def test_parameter_unknown_name(tmp_path):
    data = base()
    data["parameters"]["p"] = "zz + 1"
    raises_at(tmp_path, data, "parameters.p", "unknown name 'zz'")


@pytest.mark.parametrize("name", ["t", "z", "eye", "diag", "zeros", "ones", "sin", "sqrt", "pi", "e"])
def test_reserved_parameter_names(tmp_path, name):
    data = base()
    data["parameters"][name] = 1
    raises_at(tmp_path, data, f"parameters.{name}", "is a reserved name")


@pytest.mark.parametrize("name", ["_x", "1a", "a-b", "if", "lambda"])
def test_invalid_parameter_names(tmp_path, name):
    data = base()
    data["parameters"][name] = 1
    raises_at(tmp_path, data, f"parameters.{name}", "is not a valid parameter name")


def test_parameter_non_finite(tmp_path):
    data = base()
    data["parameters"]["p"] = "1e300*1e300"
    raises_at(tmp_path, data, "parameters.p", "evaluates to a non-finite number")


# --------------------------------------------------------------------------- matrix helpers


def _decoder_a(text: str) -> np.ndarray:
    """Load ``text`` as decoder.A through the whole loader (B, C sized to match)."""
    from spikecert.spec.loader import _Context

    data = base()
    data["decoder"]["A"] = text
    n = _Context({"k": 3.0, "l": 10.0}).matrix(text, "decoder.A").shape[0]
    data["decoder"]["B"] = [[1]] * n
    data["decoder"]["C"] = [[1] * n]
    return np.asarray(load_spec_data(data).loops[0].decoder.A)


@pytest.mark.parametrize("text, expected", [
    ("eye(2)", np.eye(2)),
    ("diag(1, 2)", np.diag([1.0, 2.0])),
    ("diag([1, 2, 3])", np.diag([1.0, 2.0, 3.0])),
    ("-diag(1, 2)", -np.diag([1.0, 2.0])),
    ("2*eye(2)", 2 * np.eye(2)),
    ("eye(2)*l", 10 * np.eye(2)),
    ("-l*eye(3) + diag(1, 2, 3)", np.diag([-9.0, -8.0, -7.0])),
    ("zeros(2, 2) - eye(2)", -np.eye(2)),
    ("ones(2) - eye(2)", np.ones((2, 2)) - np.eye(2)),
    ("diag(1, 2)*diag(3, 4)", np.diag([3.0, 8.0])),
    ("[[1, 2], [3, 4]]", np.array([[1.0, 2.0], [3.0, 4.0]])),
    ("-diag(k/2, sqrt(4))", -np.diag([1.5, 2.0])),
])
def test_matrix_helpers(text, expected):
    np.testing.assert_array_equal(_decoder_a(text), expected)


def test_zeros_rectangular():
    data = base()
    data["plant"].update(A="zeros(3, 3)", B="ones(3, 1)", C="eye(3)")
    data["decoder"].update(A="-eye(3)", B="eye(3)", C="eye(3)")
    data["controller"]["D"] = "zeros(1, 3)"
    loop = load_spec_data(data).loops[0]
    assert loop.plant.A.shape == (3, 3) and not loop.plant.A.any()
    assert loop.controller.D.shape == (1, 3)
    from spikecert.spec.loader import _Context

    np.testing.assert_array_equal(_Context({}).matrix("zeros(2, 3)", "x"), np.zeros((2, 3)))
    np.testing.assert_array_equal(_Context({}).matrix("2*ones(2, 3)", "x"), 2 * np.ones((2, 3)))


@pytest.mark.parametrize("text, match", [
    ("eye(2.5)", r"eye\(\) needs whole-number sizes"),
    ("eye(-1)", r"eye\(\) needs whole-number sizes"),
    ("eye(1e9)", r"eye\(\) needs whole-number sizes"),
    ("eye(2, 3)", r"eye\(\) takes one size"),
    ("zeros(1, 2, 3)", r"zeros\(\) takes one or two sizes"),
    ("diag()", r"diag\(\) needs numbers or one list"),
    ("diag(1, [2, 3])", r"diag\(\) needs numbers or one list"),
    ("eye(n=2)", "takes no keyword arguments"),
    ("eye(2) + eye(3)", r"adds shapes \(2, 2\) and \(3, 3\)"),
    ("eye(2)*zeros(3, 3)", r"multiplies shapes \(2, 2\) and \(3, 3\)"),
    ("[[1, 2], [3]]", "has rows of different lengths"),
    ("eye(2", "is not a valid matrix expression"),
    ("-" * 1500 + "1", "is nested too deeply"),
    ("x" * 2001, "is too long"),
])
def test_matrix_helper_errors(tmp_path, text, match):
    data = base()
    data["decoder"]["A"] = text
    raises_at(tmp_path, data, "decoder.A", match)


def test_matrix_text_sized_by_a_parameter():
    data = base()
    data["parameters"]["n"] = 2
    data["plant"].update(A="eye(n)", B="ones(n, 1)", C="eye(n)")
    data["decoder"].update(A="-l*eye(n)", B="l*eye(n)", C="eye(n)")
    data["controller"]["D"] = "zeros(1, n)"
    loop = load_spec_data(data).loops[0]
    np.testing.assert_array_equal(loop.decoder.A, -10 * np.eye(2))


# --------------------------------------------------------------------------- encoder and thresholds


def _two_channel() -> dict:
    data = base()
    data["plant"].update(A="-eye(2)", B="eye(2)", C="eye(2)")
    data["decoder"].update(A="-l*eye(2)", B="l*eye(2)", C="eye(2)")
    data["controller"]["D"] = "-eye(2)"
    return data


def _analysis(data: dict, thresholds) -> None:
    """analysis.thresholds, and no encoder.threshold (a threshold in both places is refused)."""
    data["analysis"] = {"thresholds": thresholds}
    data["encoder"].pop("threshold", None)


def test_thresholds_scalar_list():
    data = _two_channel()
    _analysis(data, [0.01, 0.1, "2/l"])
    study = load_spec_data(data)
    assert study.deltas == (0.01, 0.1, 0.2)
    for d, loop in zip(study.deltas, study.loops):
        np.testing.assert_array_equal(loop.encoder.thresholds, np.full((2, 2), d))
        np.testing.assert_array_equal(loop.encoder.amplitudes, loop.encoder.thresholds)


def test_a_threshold_given_twice_is_refused():
    data = _two_channel()
    _analysis(data, [0.01, 0.1, "1/l"])  # l = 10: 0.1 twice, one case
    with pytest.raises(SpecError, match=r"analysis\.thresholds: lists Delta = 0\.1 twice \(entries 1 and 2\)"):
        load_spec_data(data)


def _refused(path: Path, match: str) -> SpecError:
    with pytest.raises(SpecError, match=match) as info:
        load_spec(path)
    assert info.value.file == str(path) and "\n" not in str(info.value)
    return info.value


def test_a_threshold_in_both_places_is_refused_naming_both(tmp_path):
    """encoder.threshold was silently ignored when analysis.thresholds was given (issue 24,
    defect 6): the spec must say which it means."""
    data = base()
    data["analysis"] = {"thresholds": [0.02, 0.1]}
    file = tmp_path / "both.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    err = _refused(file, "both given")
    assert err.path == "encoder.threshold" and err.found == data["encoder"]["threshold"]
    assert str(err) == (f"{file}: encoder.threshold: and analysis.thresholds both given: one of them would be "
                        f"ignored (found {data['encoder']['threshold']!r}); expected the thresholds in one place: "
                        "analysis.thresholds = [...] (every case to certify; remove encoder.threshold) or "
                        "encoder.threshold alone (one case; remove analysis.thresholds)")
    del data["encoder"]["threshold"]  # either place alone loads
    file.write_text(json.dumps(data), encoding="utf-8")
    assert load_spec(file).deltas == (0.02, 0.1)


def test_a_link_threshold_and_analysis_thresholds_are_refused(tmp_path):
    data = tomllib.loads((EXAMPLES_DIR / "cart_pendulum_both.toml").read_text(encoding="utf-8"))
    data["links"]["actuator"]["encoder"]["threshold"] = 0.2
    file = tmp_path / "both.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    err = _refused(file, "both given")
    assert err.path == "links.actuator.encoder.threshold" and "remove links.actuator.encoder.threshold" in str(err)


def test_threshold_from_encoder_when_no_analysis():
    study = load_spec_data(_two_channel())
    assert study.deltas == (0.01,)


def test_thresholds_per_neuron():
    data = _two_channel()
    _analysis(data, [[[0.1, 0.2], [0.3, 0.4]], [0.5, 0.6]])
    study = load_spec_data(data)
    np.testing.assert_array_equal(study.loops[0].encoder.thresholds, [[0.1, 0.2], [0.3, 0.4]])
    np.testing.assert_array_equal(study.loops[1].encoder.thresholds, [[0.5, 0.5], [0.6, 0.6]])
    assert study.deltas[0] == ((0.1, 0.2), (0.3, 0.4))


@pytest.mark.parametrize("thresholds, path, match", [
    ([[[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]], "analysis.thresholds[0]", r"is 3x2; expected 2x2"),
    ([[0.1, 0.2, 0.3]], "analysis.thresholds[0]", "has length 3; expected length 2"),
    ([0.1, -0.1], "analysis.thresholds[1]", "has a threshold <= 0"),
    ([0.0], "analysis.thresholds[0]", "has a threshold <= 0"),
    ([], "analysis.thresholds", "is not a non-empty list"),
    (0.1, "analysis.thresholds", "is not a non-empty list"),
])
def test_threshold_errors(tmp_path, thresholds, path, match):
    data = _two_channel()
    _analysis(data, thresholds)
    raises_at(tmp_path, data, path, match)


def test_no_threshold_anywhere(tmp_path):
    data = base()
    del data["encoder"]["threshold"]
    raises_at(tmp_path, data, "analysis.thresholds", "no threshold given")


def test_amplitude_ratio_per_neuron():
    data = _two_channel()
    data["encoder"]["amplitude_ratio"] = [[1, 1], [2, 2]]
    enc = load_spec_data(data).loops[0].encoder
    np.testing.assert_array_equal(enc.amplitudes, [[0.01, 0.01], [0.02, 0.02]])
    np.testing.assert_array_equal(enc.ratios, [[1, 1], [2, 2]])


def test_amplitude_ratio_positive(tmp_path):
    data = base()
    data["encoder"]["amplitude_ratio"] = 0
    raises_at(tmp_path, data, "encoder.amplitude_ratio", "has an entry <= 0")


def test_initial_potential_fraction():
    data = _two_channel()
    data["encoder"]["initial_potential"] = [[0, 1], [0.5, 0.25]]
    enc = load_spec_data(data).loops[0].encoder
    np.testing.assert_allclose(enc.initial_potential, [[0, 0.01], [0.005, 0.0025]], rtol=1e-15)


@pytest.mark.parametrize("value", [1.5, -0.1, [[0, 1.01], [0, 0]], [0, -1e-9]])
def test_initial_potential_outside_unit_interval(tmp_path, value):
    data = _two_channel()
    data["encoder"]["initial_potential"] = value
    raises_at(tmp_path, data, "encoder.initial_potential", r"is outside \[0, 1\]")


# --------------------------------------------------------------------------- controller


def test_observer_controller_from_pole_lists():
    data = base()
    data["controller"] = {"type": "observer", "state_poles": [-2], "observer_poles": [-3, -4]}
    c = load_spec_data(data).loops[0].controller
    assert isinstance(c, ObserverController)
    assert c.K.shape == (1, 2) and c.L.shape == (2, 1)
    np.testing.assert_allclose(np.sort(np.real(c.design["achieved_observer_poles"])), [-4, -3], rtol=1e-9)


def test_observer_design_error_is_a_spec_error_at_controller(tmp_path, examples_dir):
    file = examples_dir / "broken" / "repeated_decoder_eigenvalue.toml"
    with pytest.raises(SpecError, match=r"mode lambda = -5.*is uncontrollable") as info:
        load_spec(file)
    assert info.value.path == "controller"
    assert str(info.value).startswith(f"{file}: controller: ")


@pytest.mark.parametrize("change, path, match", [
    ({"type": "pid"}, "controller.type", "is not a known controller type"),
    ({"state_poles": [-1]}, "controller.state_poles", "does not apply to an LTI controller"),
    ({"u0": [1, 2]}, "controller.u0", "has length 2; expected length 1"),
])
def test_controller_errors(tmp_path, change, path, match):
    data = base()
    data["controller"].update(change)
    raises_at(tmp_path, data, path, match)


def test_observer_rejects_lti_matrices(tmp_path):
    data = base()
    data["controller"] = {"type": "observer", "state_poles": [-2], "observer_poles": [-3, -4], "D": [[1]]}
    raises_at(tmp_path, data, "controller.D", "does not apply to an observer controller")


# --------------------------------------------------------------------------- signals


def test_noise_signals_and_bounds():
    data = _two_channel()
    data["noise"] = {"signals": ["0.2*sin(2*pi*l*t)", 0], "bounds": ["none", 0.5]}
    noise = load_spec_data(data).loops[0].noise
    assert noise.expressions[1] is None
    assert noise.bounds == (None, 0.5)
    assert noise.values(0.025)[0] == pytest.approx(0.2, rel=1e-12)


@pytest.mark.parametrize("noise, path, match", [
    ({"signals": ["sin(t)"]}, "noise.signals", "has 1 entries; expected a list of 2 expressions"),
    ({"signals": ["sin(t)", "x"]}, "noise.signals[1]", "unknown name 'x'"),
    ({"bounds": ["none", -1]}, "noise.bounds[1]", "is negative"),
    ({"signal": ["sin(t)", 0]}, "noise.signal", r"did you mean 'signals'"),
])
def test_noise_errors(tmp_path, noise, path, match):
    data = _two_channel()
    data["noise"] = noise
    raises_at(tmp_path, data, path, match)


# --------------------------------------------------------------------------- simulation grid


def test_reference_grid_has_100_initial_conditions(reference_study):
    sim = reference_study.simulation
    ics = sim.initial_conditions
    assert ics.shape == (100, 4)
    values = 2 * np.pi * np.arange(10) / 10
    np.testing.assert_allclose(np.unique(ics[:, 0]), values, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.unique(ics[:, 2]), values, rtol=0, atol=1e-15)
    assert not ics[:, 1].any() and not ics[:, 3].any()
    assert ics.max() < 2 * np.pi  # endpoint excluded by default
    assert sim.horizon == 10 and sim.window == (9.0, 10.0)
    np.testing.assert_allclose(sim.figure_initial_condition,
                               [-1.5 * np.pi, 0, -(1.5 * np.pi - 0.1), 0], rtol=1e-14)
    assert reference_study.deltas == (0.01, 0.1, 1.0)


def test_grid_endpoint_option():
    data = base()
    data["simulation"] = {"grid": [{"start": 0, "stop": "2*pi", "num": 10, "endpoint": True}]}
    ics = load_spec_data(data).simulation.initial_conditions
    assert ics.shape == (10, 1)
    assert ics[-1, 0] == pytest.approx(2 * np.pi, rel=1e-15)
    np.testing.assert_allclose(np.diff(ics[:, 0]), 2 * np.pi / 9, rtol=1e-12)


def test_grid_mixes_ranges_lists_and_scalars():
    data = _two_channel()
    data["simulation"] = {"grid": [{"start": -1, "stop": 1, "num": 3, "endpoint": True}, [0.5, 0.7]]}
    ics = load_spec_data(data).simulation.initial_conditions
    assert ics.shape == (6, 2)
    assert {tuple(r) for r in ics} == {(a, b) for a in (-1.0, 0.0, 1.0) for b in (0.5, 0.7)}


def test_grid_of_a_plant_with_more_states_than_numpy_has_dimensions():
    """A grid over 40 plant states (numpy's meshgrid stops at 32 axes: a RuntimeError
    traceback before issue 28) is the product of its axes, the last varying fastest."""
    n = 40
    data = base()
    data["plant"] = {"A": (-np.eye(n)).tolist(), "B": np.eye(n, 1).tolist(), "C": np.eye(1, n).tolist()}
    data["simulation"] = {"grid": [[-0.5, 0.5]] + [0] * (n - 2) + [[1, 2, 3]]}
    ics = load_spec_data(data).simulation.initial_conditions
    assert ics.shape == (6, n)
    assert ics[:, 0].tolist() == [-0.5] * 3 + [0.5] * 3 and ics[:, -1].tolist() == [1, 2, 3] * 2
    assert not ics[:, 1:-1].any()


@pytest.mark.parametrize("sim, path, match", [
    ({"grid": [0, 0]}, "simulation.grid", "is not one entry per plant state"),
    ({"grid": [{"start": 0, "stop": 1, "num": 0}]}, "simulation.grid[0].num", r"is not a whole number"),
    ({"grid": [{"start": 0, "stop": 1, "num": True}]}, "simulation.grid[0].num", r"is not a whole number"),
    ({"grid": [{"start": 0, "stop": 1, "endpoint": 1}]}, "simulation.grid[0].endpoint", "is not true/false"),
    ({"grid": [{"stop": 1}]}, "simulation.grid[0].start", "is missing"),
    ({"grid": [0], "initial_conditions": [[0]]}, "simulation.grid", "both given"),
    ({"horizon": -1}, "simulation.horizon", "is not positive"),
    ({"horizon": 10, "window": [5, 20]}, "simulation.window", r"is not inside \[0, horizon\]"),
    ({"initial_conditions": [[0, 1]]}, "simulation.initial_conditions", "has rows of length 2"),
])
def test_simulation_errors(tmp_path, sim, path, match):
    data = base()
    data["simulation"] = sim
    raises_at(tmp_path, data, path, match)


def test_both_examples_load(reference_study, cart_spec):
    cart = load_spec(cart_spec)
    assert cart.deltas == (1e-4, 1e-3, 1e-2)
    assert cart.simulation.initial_conditions.shape == (9, 4)
    c = cart.loops[0].controller
    assert isinstance(c, ObserverController) and c.K.shape == (1, 6) and c.L.shape == (6, 2)
    ref = reference_study.loops[0]
    assert isinstance(ref.controller, ObserverController)
    assert ref.controller.K.shape == (1, 8) and ref.controller.L.shape == (8, 4)
    assert ref.plant.nonlinearity is not None and ref.controller.copy_nonlinearity


def test_every_error_names_file_and_path_for_example_mutations(tmp_path, cart_spec):
    """Mutate the cart-pendulum example a few ways: always a located SpecError."""
    data = tomllib.loads(cart_spec.read_text())
    cases = [
        (("plant", "B"), [[0], [1], [0]], "plant.B"),
        (("decoder", "B"), "eye(3)", "decoder.B"),
        (("controller", "state_poles"), [-1, -2], "controller"),
        (("controller", "observer_poles"), [-1, -1, -1, -2, -3, -4], "controller"),
        (("noise", "signals"), ["sin(t)", "cos(w*t)"], "noise.signals[1]"),
    ]
    for (section, key), value, path in cases:
        d = copy.deepcopy(data)
        d[section][key] = value
        raises_at(tmp_path, d, path, ".")


def test_grid_with_too_many_initial_conditions_is_rejected(tmp_path):
    from spikecert.spec.loader import MAX_INITIAL_CONDITIONS

    text = (Path(__file__).resolve().parents[2] / "examples" / "cart_pendulum.toml").read_text()
    text = text.replace("num = 3", "num = 1000")
    spec = tmp_path / "huge.toml"
    spec.write_text(text)
    with pytest.raises(SpecError,
                       match=rf"simulation.grid: has 1000000 initial conditions.*at most {MAX_INITIAL_CONDITIONS}"):
        load_spec(spec)
