"""The pipeline bindings: Vocabulary, vlad, Map, and round trips with the
vpr CLI (the same vocabulary and map files, byte for byte, and the same
query answers)."""
import json
import os
import shutil

import numpy as np
import pytest

import vpr
from conftest import FIXTURES, image

TRAINING = ["aero1", "aero3", "graf1", "graf3", "box_in_scene"]
REFERENCE = ["basketball1", "box", "building", "leuvenA", "baboon", "graf1"]


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipeline")
    for name, stems in (("training", TRAINING), ("reference", REFERENCE)):
        os.makedirs(root / name)
        for s in stems:
            shutil.copy(os.path.join(FIXTURES, "images", s + ".png"), root / name / (s + ".png"))
    return root


def test_vocabulary_trains_deterministically_on_matrices():
    _, desc = vpr.ORB_create().detectAndCompute(image("graf1"), None)
    a = vpr.Vocabulary.train(desc, 8, seed=5)
    b = vpr.Vocabulary.train(desc, 8, seed=5)
    assert (a.words, a.dim) == (8, 32) and a.centroids.shape == (8, 32) and a.centroids.dtype == np.float32
    assert np.array_equal(a.centroids, b.centroids)
    assert not np.array_equal(a.centroids, vpr.Vocabulary.train(desc, 8, seed=6).centroids)
    bits = vpr.Vocabulary.train(desc, 8, seed=5, binary_mode="bits")
    assert bits.dim == 256
    _, sift = vpr.SIFT_create().detectAndCompute(image("box"), None)
    assert vpr.Vocabulary.train(sift, 4).dim == 128
    with pytest.raises(ValueError):
        vpr.Vocabulary.train(desc, 8, binary_mode="nibbles")
    with pytest.raises(TypeError):
        vpr.Vocabulary.train(desc.astype(np.int32), 8)
    with pytest.raises(vpr.error):
        vpr.Vocabulary.train(desc[:3], 8)  # fewer rows than words


def test_vlad_is_a_unit_vector_and_zero_for_nothing():
    _, desc = vpr.ORB_create().detectAndCompute(image("graf1"), None)
    voc = vpr.Vocabulary.train(desc, 8, seed=1)
    v = vpr.vlad(voc, desc)
    assert v.shape == (8 * 32,) and v.dtype == np.float32
    assert abs(float(np.linalg.norm(v.astype(np.float64))) - 1.0) < 1e-5
    assert np.array_equal(v, vpr.vlad(voc, desc))
    assert not np.any(vpr.vlad(voc, None))
    _, sift = vpr.SIFT_create().detectAndCompute(image("box"), None)
    with pytest.raises(vpr.error, match="dimensions"):
        vpr.vlad(voc, sift)


def test_files_are_the_clis_byte_for_byte(folders, vpr_cli, tmp_path):
    voc = vpr.Vocabulary.train_folder(folders / "training", "orb", words=16, seed=3)
    voc.save(tmp_path / "py.vocab")
    vpr_cli("vocab", "--detector", "orb", "--images", folders / "training", "--out", tmp_path / "cli.vocab",
            "--words", 16, "--seed", 3)
    assert (tmp_path / "py.vocab").read_bytes() == (tmp_path / "cli.vocab").read_bytes()
    loaded = vpr.Vocabulary.load(tmp_path / "cli.vocab")
    assert np.array_equal(loaded.centroids, voc.centroids) and loaded.detector == voc.detector

    m = vpr.Map.build(folders / "reference", loaded)
    m.save(tmp_path / "py.vprmap")
    vpr_cli("map", "--vocab", tmp_path / "cli.vocab", "--images", folders / "reference",
            "--out", tmp_path / "cli.vprmap")
    assert (tmp_path / "py.vprmap").read_bytes() == (tmp_path / "cli.vprmap").read_bytes()
    assert len(m) == len(REFERENCE) and m.names == sorted(s + ".png" for s in REFERENCE)
    assert m.detector == vpr.canonical("orb") and m.vlad_dim == 16 * 32


def test_queries_answer_as_the_cli_does(folders, vpr_cli, tmp_path):
    voc = vpr.Vocabulary.train_folder(folders / "training", "orb", words=16, seed=3)
    vpr.Map.build(folders / "reference", voc).save(tmp_path / "m.vprmap")
    m = vpr.Map.load(tmp_path / "m.vprmap")
    queries = [os.path.join(FIXTURES, "images", s + ".png") for s in ("graf3", "box_in_scene")]
    cli = json.loads(vpr_cli("query", tmp_path / "m.vprmap", *queries, "--top", 3, "--json"))
    for q, answer in zip(queries, cli):
        loc = m.query(vpr.imread(q), top=3)
        assert len(loc.names) == 3 and loc.keypoints > 0 and not loc.empty
        assert set(loc.timings) == {"extract", "vlad", "search", "total"}
        text = json.dumps(answer)
        for name, d in zip(loc.names, loc.distances):
            assert name in text
        ranked = answer.get("ranked") or answer.get("results") or answer.get("matches")
        assert ranked is not None, f"unexpected CLI JSON: {text[:200]}"
        assert [r["name"] for r in ranked] == loc.names
        assert [np.float32(r["distance"]) for r in ranked] == [np.float32(d) for d in loc.distances]
    # graf1.png is in the map: it finds itself at distance 0.
    self_query = m.query(image("graf1"), top=1)
    assert self_query.names == ["graf1.png"] and self_query.distances[0] == 0.0
    assert m.query(np.zeros((100, 100), np.uint8)).empty


def test_bad_files_are_errors(tmp_path):
    (tmp_path / "junk.vprmap").write_bytes(b"not a map")
    with pytest.raises(vpr.error):
        vpr.Map.load(tmp_path / "junk.vprmap")
    with pytest.raises(vpr.error):
        vpr.Vocabulary.load(tmp_path / "missing.vocab")
    _, desc = vpr.ORB_create().detectAndCompute(image("graf1"), None)
    with pytest.raises(ValueError, match="detector"):
        vpr.Map.build(tmp_path, vpr.Vocabulary.train(desc, 4))


def test_the_localiser_answers_as_vpr_localise_does(folders, vpr_cli, tmp_path):
    voc = vpr.Vocabulary.train_folder(folders / "training", "orb", words=16, seed=3)
    voc.save(tmp_path / "v.vocab")
    m = vpr.Map.build(folders / "reference", voc, verify_keypoints=300)
    m.save(tmp_path / "py.vprmap")
    vpr_cli("map", "--vocab", tmp_path / "v.vocab", "--images", folders / "reference",
            "--verify-keypoints", 300, "--out", tmp_path / "cli.vprmap")
    assert (tmp_path / "py.vprmap").read_bytes() == (tmp_path / "cli.vprmap").read_bytes()

    frames = tmp_path / "frames"
    os.makedirs(frames)
    stream = ("aero1", "aero3", "basketball1")  # one frame size, file-name order
    for s in stream:
        shutil.copy(os.path.join(FIXTURES, "images", s + ".png"), frames / (s + ".png"))
    lines = vpr_cli("localise", tmp_path / "cli.vprmap", "--images", frames, "--verify", 3,
                    "--sequence", 2, "--jsonl", "-")
    cli = [json.loads(line) for line in lines.splitlines() if line.strip()]
    loc = vpr.Localiser(m, verify=3, sequence=2)
    assert len(cli) == len(stream)
    for i, (s, answer) in enumerate(zip(stream, cli)):
        fix = loc.push(image(s))
        assert fix.frame == i == answer["frame"]
        assert (fix.place, fix.reference, fix.inliers, fix.confident, fix.keypoints) == (
            answer["place"], answer["reference"], answer["inliers"], answer["confident"], answer["keypoints"])
        assert np.float32(fix.distance) == np.float32(answer["distance"])
        assert fix.confidence == answer["confidence"]
        assert set(fix.timings) == {"extract", "vlad", "search", "verify", "sequence", "total"}
    assert fix.reference == "basketball1.png" and fix.confident
    # A reference pushed alone finds itself, verified.
    first = vpr.Localiser(m, verify=3).push(image("graf1"))
    assert first.reference == "graf1.png" and first.confident and first.inliers >= 100
    with pytest.raises(vpr.error, match="verification"):
        vpr.Localiser(vpr.Map.build(folders / "reference", voc), verify=3)
    with pytest.raises(ValueError, match="model"):
        vpr.Localiser(m, model="affine")


def test_vectors_are_what_vpr_export_writes(folders, vpr_cli, tmp_path):
    voc = vpr.Vocabulary.train_folder(folders / "training", "orb", words=16, seed=3)
    voc.save(tmp_path / "v.vocab")
    for compact in ("none", "int8", "pca:dims=4"):
        path = tmp_path / f"{compact}.vprmap"
        vpr_cli("map", "--vocab", tmp_path / "v.vocab", "--images", folders / "reference",
                "--compact", compact, "--out", path)
        out = tmp_path / f"export-{compact}"
        vpr_cli("export", path, "--format", "npy", "--out", out)
        m = vpr.Map.load(path)
        v = m.vectors()
        assert v.dtype == np.float32 and v.shape == (len(m), m.index_dim)
        assert np.array_equal(v, np.load(out / "vectors.npy")), compact
        assert (out / "names.txt").read_text().split("\n")[:len(m)] == m.names
    # The nearest row to a reference's own vector is itself: the rows are the searched space.
    m = vpr.Map.load(tmp_path / "none.vprmap")
    v = m.vectors()
    q = m.query(image("graf1"), top=1)
    assert int(np.argmin(((v - v[q.indices[0]]) ** 2).sum(axis=1))) == q.indices[0]
