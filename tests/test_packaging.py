"""The installed package: package list in step with the tree, built-in models present."""

import re

from helpers import REPO

from srs_drake.musculoskeletal.model_files import BUILTIN_MODELS, builtin_model_dir


def test_package_list_matches_source_tree():
    text = (REPO / "pyproject.toml").read_text()
    block = re.search(r"^packages = \[(.*?)\]", text, re.S | re.M).group(1)
    listed = set(re.findall(r'"([^"]+)"', block))
    found = {".".join(p.relative_to(REPO).parent.parts)
             for p in (REPO / "srs_drake").rglob("__init__.py")}
    assert listed == found | {"srs_drake._builtin_models"}
    assert '"srs_drake._builtin_models" = "models"' in text


def test_builtin_models_are_installed_as_a_package():
    import importlib.util

    assert importlib.util.find_spec("srs_drake._builtin_models") is not None


def test_builtin_models_resolve():
    for name in BUILTIN_MODELS:
        d = builtin_model_dir(name)
        for f in ("model.sdf", "model.json", "muscles.json"):
            assert (d / f).is_file()


def test_opensim_made_trials_are_installed():
    from srs_drake.fit.run import OPENSIM_TRIALS, opensim_trial_activations, opensim_trial_folder

    for name in OPENSIM_TRIALS:
        folder = opensim_trial_folder(name)
        assert (folder / "id.sto").is_file() and (folder / "ik.mot").is_file()
        assert len(list(folder.glob("*_MomentArm_*.sto"))) == 3
    assert len(opensim_trial_activations()) == 9
