"""Tests of the posegen Python module against the posegen CLI.

Run by CTest with Debian's python3 and PYTHONPATH=build/python:
  test_module.py module      generation, kinematics and bad input; needs only the repository
  test_module.py evaluator   the evaluator against `posegen evaluate --json`; needs ../shared
                             (or $POSEGEN_SHARED) and exits 77, CTest's skip, when it is absent.
POSEGEN_BINARY names the CLI to compare with.
"""
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import numpy as np

import posegen

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BINARY = os.environ.get("POSEGEN_BINARY", os.path.join(REPO, "build", "posegen"))


def shared_dir():
    variable = os.environ.get("POSEGEN_SHARED")
    if variable:
        return variable if os.path.isdir(variable) else None
    beside = os.path.join(REPO, "..", "shared")
    return os.path.realpath(beside) if os.path.isdir(beside) else None


def readme_examples():
    """The ```python blocks of README.md, then of docs/python.md, in order: the README's generation
    example and the Python reference page's evaluator example."""
    blocks = []
    for page in ("README.md", os.path.join("docs", "python.md")):
        with open(os.path.join(REPO, page)) as f:
            blocks += [block.split("\n```", 1)[0] for block in f.read().split("```python\n")[1:]]
    return blocks


def run_example(code):
    """Runs README code as a user would: Debian's python3 in the checkout, posegen from PYTHONPATH."""
    environment = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.abspath(posegen.__file__)))
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=environment, capture_output=True, text=True)
    if done.returncode != 0:
        raise AssertionError("the README example failed:\n" + done.stderr)
    return done.stdout


def cli(*arguments):
    return subprocess.run([BINARY, *arguments], check=True, capture_output=True, text=True).stdout


class ModuleTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.model = posegen.Model()
        cls.scratch = tempfile.TemporaryDirectory()

    @classmethod
    def tearDownClass(cls):
        cls.scratch.cleanup()

    def test_the_issue_one_liner_and_the_readme_example(self):
        self.assertEqual(self.model.generate("run", 4).shape, (4, 60, 24, 3))
        examples = readme_examples()
        self.assertEqual(len(examples), 2)
        printed = run_example(examples[0]).split()
        self.assertEqual(printed[0], self.model.variant)
        self.assertLess(float(printed[-1]), 1e-5)  # IK then FK gives the motions back

    def test_model_describes_itself(self):
        self.assertEqual(self.model.actions, posegen.actions())
        self.assertEqual(len(self.model.actions), 12)
        self.assertIn(self.model.variant, ("a2m", "init", "gcn", "proposed", "proposed-plus"))
        self.assertGreater(self.model.iterations, 0)
        self.assertEqual(self.model.config["variant"], self.model.variant)

    def test_generate_matches_the_cli_bit_for_bit(self):
        out = os.path.join(self.scratch.name, "run.npy")
        cli("generate", "--action", "run", "--count", "5", "--frames", "40", "--seed", "11", "--out", out)
        from_cli = np.load(out)  # (N, T, 72) float32
        from_python = self.model.generate("run", 5, frames=40, seed=11)
        self.assertEqual(from_python.dtype, np.float32)
        self.assertEqual(from_python.shape, (5, 40, 24, 3))
        self.assertTrue(np.array_equal(from_python.reshape(5, 40, 72), from_cli))
        np.testing.assert_array_equal(np.load(out.replace(".npy", "_labels.npy")), np.full(5, posegen.actions().index("run")))
        # And at another temperature, which changes the motions.
        cli("generate", "--action", "run", "--count", "5", "--frames", "40", "--seed", "11", "--temperature", "0.6", "--out", out)
        cooler = self.model.generate("run", 5, frames=40, seed=11, temperature=0.6)
        self.assertTrue(np.array_equal(cooler.reshape(5, 40, 72), np.load(out)))
        self.assertFalse(np.array_equal(cooler, from_python))

    def test_a_packaged_guidance_scale_is_the_default_everywhere(self):
        # A model trained with condition dropout, shipped with its chosen scale.
        run = os.path.join(REPO, "results", "humanact12", "levers-10k", "models", "dropout-0.1-refit")
        package = os.path.join(self.scratch.name, "guided")
        printed = cli("package", "--run", run, "--out", package, "--guidance", "1.5")
        self.assertIn("guidance 1.5 by default", printed)
        guided, trained = posegen.Model(package), posegen.Model(run)
        self.assertEqual((guided.guidance, trained.guidance), (1.5, 1.0))
        by_default = guided.generate("drink", 3, frames=30, seed=2)
        np.testing.assert_array_equal(by_default, trained.generate("drink", 3, frames=30, seed=2, guidance=1.5))
        np.testing.assert_array_equal(guided.generate("drink", 3, frames=30, seed=2, guidance=1),
                                      trained.generate("drink", 3, frames=30, seed=2))
        self.assertFalse(np.array_equal(by_default, trained.generate("drink", 3, frames=30, seed=2)))
        out = os.path.join(self.scratch.name, "guided.npy")
        cli("generate", "--model", package, "--action", "drink", "--count", "3", "--frames", "30", "--seed", "2", "--out", out)
        np.testing.assert_array_equal(np.load(out), by_default.reshape(3, 30, 72))
        refused = subprocess.run([BINARY, "package", "--run", os.path.join(REPO, "models", "default"), "--out",
                                  os.path.join(self.scratch.name, "refused"), "--guidance", "2"], capture_output=True, text=True)
        self.assertNotEqual(refused.returncode, 0)
        self.assertEqual(refused.stderr.count("\n"), 1, refused.stderr)
        self.assertIn("--guidance: needs a model trained with the action dropped", refused.stderr)

    def test_directed_generation_matches_the_cli_bit_for_bit(self):
        # A smooth clip standing away from the origin, with bones unlike the model's mean ones.
        time = np.arange(30)[:, None, None]
        poses = 0.3 * np.sin(0.2 * time + np.arange(72).reshape(1, 24, 3))
        poses[:, 0] = [0.4, -0.9, 2.5]
        clip = posegen.fk(poses, 0.08 + 0.004 * np.arange(24))  # (30, 24, 3) float64
        clip_path = os.path.join(self.scratch.name, "clip.npy")
        np.save(clip_path, clip)
        out = os.path.join(self.scratch.name, "directed.npy")

        cli("generate", "--action", "walk", "--count", "3", "--seed", "2", "--start-pose", clip_path + ":7", "--out", out)
        started = self.model.generate("walk", 3, seed=2, start_pose=clip[7])
        self.assertTrue(np.array_equal(started.reshape(3, 60, 72), np.load(out)))
        self.assertTrue(np.array_equal(started, self.model.generate("walk", 3, seed=2, start_pose=clip_path + ":7")))
        self.assertTrue(np.array_equal(started[:, 0], np.broadcast_to(clip[7].astype(np.float32), (3, 24, 3))))

        cli("generate", "--action", "sit", "--frames", "50", "--prefix", clip_path, "--prefix-frames", "12", "--out", out)
        continued = self.model.generate("sit", frames=50, prefix=clip, prefix_frames=12)
        self.assertTrue(np.array_equal(continued.reshape(1, 50, 72), np.load(out)))
        self.assertTrue(np.array_equal(continued, self.model.generate("sit", frames=50, prefix=clip[:12])))
        self.assertTrue(np.array_equal(continued[0, :12], clip[:12].astype(np.float32)))

        cli("generate", "--actions", "walk:30,sit:40", "--count", "2", "--out", out)
        chained = self.model.generate(actions=[("walk", 30), ("sit", 40)], count=2)
        self.assertTrue(np.array_equal(chained.reshape(2, 30 + 15 + 40, 72), np.load(out)))  # a 15-frame transition between
        self.assertTrue(np.array_equal(chained, self.model.generate(actions="walk:30,sit:40", count=2)))
        labels = np.load(out.replace(".npy", "_labels.npy"))
        np.testing.assert_array_equal(labels[1], [1] * 30 + [-1] * 15 + [6] * 40)
        joined, joined_labels = self.model.generate(actions="walk:30,sit:40", count=2, return_labels=True)
        self.assertTrue(np.array_equal(joined, chained))
        self.assertTrue(np.array_equal(joined_labels, labels))
        self.assertEqual(joined_labels.dtype, np.int64)

        cli("generate", "--actions", "walk:30,sit:40", "--transition-frames", "4", "--count", "2", "--out", out)
        quick, quick_labels = self.model.generate(actions="walk:30,sit:40", count=2, transition_frames=4, return_labels=True)
        self.assertTrue(np.array_equal(quick.reshape(2, 30 + 4 + 40, 72), np.load(out)))
        np.testing.assert_array_equal(quick_labels[0], [1] * 30 + [-1] * 4 + [6] * 40)
        _, one_label = self.model.generate("walk", 3, return_labels=True)
        np.testing.assert_array_equal(one_label, [1, 1, 1])

        with self.assertRaisesRegex(posegen.Error, "^generate: give one of action or actions"):
            self.model.generate("walk", actions="sit:40")
        with self.assertRaisesRegex(posegen.Error, r"^start_pose: expected one pose \(24, 3\), got shape \(20, 3\)"):
            self.model.generate("walk", start_pose=np.zeros((20, 3)))
        with self.assertRaisesRegex(posegen.Error, "too few for prefix_frames 40"):
            self.model.generate("walk", frames=80, prefix=clip_path, prefix_frames=40)
        with self.assertRaisesRegex(posegen.Error, "^prefix: its 30 frames leave none of the 30 to sample"):
            self.model.generate("walk", frames=30, prefix=clip)
        with self.assertRaisesRegex(posegen.Error, "^prefix_frames: needs a prefix"):
            self.model.generate("walk", prefix_frames=3)
        with self.assertRaisesRegex(posegen.Error, "^--actions sot: unknown action"):
            self.model.generate(actions=[("walk", 30), ("sot", 20)])
        with self.assertRaisesRegex(posegen.Error, "needs 1 to 1000000 frames"):
            self.model.generate(actions=[("walk", 0)])
        with self.assertRaisesRegex(posegen.Error, "^transition_frames: must be at least 1"):
            self.model.generate(actions="walk:30,sit:40", transition_frames=0)
        with self.assertRaisesRegex(posegen.Error, "^transition_frames: joins the segments of actions; give actions"):
            self.model.generate("walk", transition_frames=5)

    def test_action_by_index_and_seeds(self):
        by_name = self.model.generate("run", 2, seed=3)
        by_index = self.model.generate(posegen.actions().index("run"), 2, seed=3)
        self.assertTrue(np.array_equal(by_name, by_index))
        self.assertFalse(np.array_equal(by_name, self.model.generate("run", 2, seed=4)))

    def test_interpolate_matches_the_cli(self):
        # The paper's model and the default (no --model) each against the CLI; a default without an
        # initial-frame latent must refuse on both sides, so neither check drops out when the default changes.
        out = os.path.join(self.scratch.name, "interpolated.npy")
        proposed_dir = os.path.join(REPO, "models", "proposed")
        for model, model_option in ((posegen.Model(proposed_dir), ["--model", proposed_dir]), (self.model, [])):
            command = [BINARY, "generate", *model_option, "--action", "walk", "--interpolate", "1", "2",
                       "--steps", "5", "--out", out]
            if not model.config["initial_frame_vae"]:
                self.assertNotEqual(subprocess.run(command, capture_output=True).returncode, 0)
                with self.assertRaisesRegex(posegen.Error, "no initial-frame latent"):
                    model.interpolate("walk", 1, 2)
                continue
            cli(*command[1:])
            from_python = model.interpolate("walk", 1, 2, steps=5)
            self.assertTrue(np.array_equal(from_python.reshape(5, 60, 72), np.load(out)), model_option)
        # A model without z_f has nothing to interpolate: a packaged one, tested every time.
        without_latent = posegen.Model(os.path.join(REPO, "results", "humanact12", "models", "gcn-50k"))
        self.assertFalse(without_latent.config["initial_frame_vae"])
        with self.assertRaisesRegex(posegen.Error, "no initial-frame latent"):
            without_latent.interpolate("walk", 1, 2)

    def test_write_bvh_and_json_match_the_cli_export(self):
        motions_file = os.path.join(self.scratch.name, "to_export.npy")
        cli("generate", "--action", "boxing", "--count", "3", "--frames", "30", "--seed", "7", "--out", motions_file)
        motions = self.model.generate("boxing", 3, frames=30, seed=7)
        for extension, writer in (("bvh", posegen.write_bvh), ("json", posegen.write_joints_json)):
            from_cli = os.path.join(self.scratch.name, "cli." + extension)
            from_python = os.path.join(self.scratch.name, "python." + extension)
            cli("export", motions_file, "--index", "2", "--" + extension, from_cli, "--fps", "25")
            writer(from_python, motions[2], fps=25)
            with open(from_cli, "rb") as a, open(from_python, "rb") as b:
                self.assertEqual(a.read(), b.read(), extension)
            self.assertEqual([name for name in os.listdir(self.scratch.name) if ".tmp." in name], [])
        # And back in: read_bvh gives the joints `posegen convert FILE.bvh --to joints` writes.
        joints_file = os.path.join(self.scratch.name, "from_bvh.npy")
        cli("convert", os.path.join(self.scratch.name, "python.bvh"), "--to", "joints", "--unit-scale", "0.5",
            "--out", joints_file)
        back = posegen.read_bvh(os.path.join(self.scratch.name, "python.bvh"), unit_scale=0.5)
        self.assertEqual(back.dtype, np.float64)
        self.assertTrue(np.array_equal(back.astype(np.float32), np.load(joints_file)))
        # Its frame rate, as `posegen export` keeps it when re-exporting the file.
        self.assertAlmostEqual(posegen.bvh_frame_rate(os.path.join(self.scratch.name, "python.bvh")), 25, places=5)
        with self.assertRaisesRegex(posegen.Error, "missing.bvh"):
            posegen.bvh_frame_rate(os.path.join(self.scratch.name, "missing.bvh"))
        np.testing.assert_allclose(back, 0.5 * motions[2], atol=1e-4)
        with self.assertRaisesRegex(posegen.Error, "python.bvh: has no joint named 'spine_base'"):
            posegen.read_bvh(os.path.join(self.scratch.name, "python.bvh"), skeleton="ntu25")
        # posegen's own axes (y down) kept in the file, both ways, as `export --bvh-up-axis -y`.
        kept_cli, kept = os.path.join(self.scratch.name, "kept_cli.bvh"), os.path.join(self.scratch.name, "kept.bvh")
        cli("export", motions_file, "--index", "2", "--bvh", kept_cli, "--bvh-up-axis", "-y")
        posegen.write_bvh(kept, motions[2], up_axis="-y")
        with open(kept_cli, "rb") as a, open(kept, "rb") as b:
            self.assertEqual(a.read(), b.read())
        np.testing.assert_allclose(posegen.read_bvh(kept, up_axis="-y"), motions[2], atol=1e-4)
        with self.assertRaisesRegex(posegen.Error, "^up_axis: up_axis must be"):
            posegen.write_bvh(kept, motions[2], up_axis="x")
        with self.assertRaisesRegex(posegen.Error, "^up_axis: up_axis must be"):
            posegen.read_bvh(kept, up_axis="x")
        with self.assertRaisesRegex(posegen.Error, "^unit_scale: must be a positive number"):
            posegen.read_bvh(os.path.join(self.scratch.name, "python.bvh"), unit_scale=-1.0)
        # The file's own skeleton: the dict `convert --to skeleton` writes, and, saved, a skeleton= that
        # reads the same joints in the file's joint order.
        rig = posegen.skeleton_from_bvh(os.path.join(self.scratch.name, "python.bvh"))
        rig_file = os.path.join(self.scratch.name, "rig.json")
        cli("convert", os.path.join(self.scratch.name, "python.bvh"), "--to", "skeleton", "--out", rig_file)
        with open(rig_file) as f:
            self.assertEqual(rig, json.load(f))
        self.assertEqual(len(rig["joints"]), 24)
        self.assertEqual(len(rig["left_out"]), 6)
        with open(os.path.join(os.path.dirname(__file__), "..", "..", "skeletons", "humanact12.json")) as f:
            humanact12 = json.load(f)
        columns = [humanact12["joints"].index(name) for name in rig["joints"]]
        np.testing.assert_array_equal(posegen.read_bvh(os.path.join(self.scratch.name, "python.bvh"), skeleton=rig_file),
                                      posegen.read_bvh(os.path.join(self.scratch.name, "python.bvh"))[:, columns])
        with self.assertRaisesRegex(posegen.Error, "nothing.bvh: cannot open"):
            posegen.skeleton_from_bvh(os.path.join(self.scratch.name, "nothing.bvh"))
        with open(os.path.join(self.scratch.name, "python.bvh")) as f:
            text = f.read()
        self.assertTrue(text.startswith("HIERARCHY"))
        self.assertIn("Frames: 30\nFrame Time: 0.04", text)
        # Bad input: the module's own argument names, one line each, and nothing written.
        target = os.path.join(self.scratch.name, "refused.bvh")
        with self.assertRaisesRegex(posegen.Error, r"^joints: expected one sequence \(T, 24, 3\), got \(3, 30, 24, 3\)"):
            posegen.write_bvh(target, motions)
        with self.assertRaisesRegex(posegen.Error, r"^joints: expected shape \(\.\.\., 24, 3\)"):
            posegen.write_bvh(target, motions[0, :, :23])
        with self.assertRaisesRegex(posegen.Error, "^joints: has no frames"):
            posegen.write_bvh(target, motions[0, :0])
        broken = motions[0].copy()
        broken[4, 7, 1] = np.inf
        with self.assertRaisesRegex(posegen.Error, "^joints: contains NaN or Inf"):
            posegen.write_joints_json(target, broken)
        broken[4, 7, 1] = 1e30
        with self.assertRaisesRegex(posegen.Error, r"^joints: frame 4, joint 7: value 1e\+30 is beyond 1e\+06"):
            posegen.write_bvh(target, broken)
        for fps in (0.0, -5.0, float("nan")):
            with self.assertRaisesRegex(posegen.Error, "^fps: must be a positive number"):
                posegen.write_bvh(target, motions[0], fps=fps)
        with self.assertRaisesRegex(posegen.Error, "^/nonexistent/dir/out.bvh: cannot open for writing"):
            posegen.write_bvh("/nonexistent/dir/out.bvh", motions[0])
        self.assertFalse(os.path.exists(target))

    def test_render_matches_the_cli(self):
        motions_file = os.path.join(self.scratch.name, "to_render.npy")
        cli("generate", "--action", "boxing", "--count", "1", "--frames", "24", "--seed", "5", "--out", motions_file)
        labels_file = os.path.join(self.scratch.name, "to_render_labels.npy")
        motions = self.model.generate("boxing", 1, frames=24, seed=5)
        # A GIF at 30 fps, a grid figure with a caption, each the bytes `posegen render` writes.
        for extension, flag, options, cli_options in (
                ("gif", "--gif", {"fps": 30}, ["--fps", "30"]),
                ("png", "--out", {"caption": "boxing", "every": 6, "up": "-y"},
                 ["--labels", labels_file, "--every", "6", "--up", "-y"])):
            from_cli = os.path.join(self.scratch.name, "render_cli." + extension)
            from_python = os.path.join(self.scratch.name, "render_python." + extension)
            cli("render", motions_file, flag, from_cli, *cli_options)
            posegen.render(from_python, motions[0], **options)
            with open(from_cli, "rb") as a, open(from_python, "rb") as b:
                self.assertEqual(a.read(), b.read(), extension)
        self.assertEqual([name for name in os.listdir(self.scratch.name) if ".tmp." in name], [])
        target = os.path.join(self.scratch.name, "refused.gif")
        with self.assertRaisesRegex(posegen.Error, r"^joints: expected one sequence"):
            posegen.render(target, motions)
        with self.assertRaisesRegex(posegen.Error, "^every: must be at least 1"):
            posegen.render(target, motions[0], every=0)
        with self.assertRaisesRegex(posegen.Error, "^up sideways: unknown axis"):
            posegen.render(target, motions[0], up="sideways")
        with self.assertRaisesRegex(posegen.Error, "^fps: must be a positive number"):
            posegen.render(target, motions[0], fps=-1.0)
        with self.assertRaisesRegex(posegen.Error, r"refused.jpg: unknown format \(use .gif, .mp4"):
            posegen.render(os.path.join(self.scratch.name, "refused.jpg"), motions[0])
        self.assertFalse(os.path.exists(target))

    def test_ik_then_fk_reproduces_generated_joints(self):
        joints = self.model.generate("jump", 3, seed=2).astype(np.float64)
        lengths = posegen.bone_lengths(joints[:, :1])  # (N, 1, J): each motion's first frame
        pose = posegen.ik(joints)
        self.assertEqual(pose.shape, joints.shape)
        self.assertEqual(pose.dtype, np.float64)
        np.testing.assert_allclose(posegen.fk(pose, lengths), joints, atol=1e-6)
        # float32 in, float32 out
        self.assertEqual(posegen.fk(pose.astype(np.float32), lengths.astype(np.float32)).dtype, np.float32)

    def test_ablation_matches_the_cli_json(self):
        folder = os.path.join(self.scratch.name, "ablation")
        os.makedirs(folder, exist_ok=True)

        def write(name, fid, variant=None, seed=None):
            metrics = {metric: {"mean": mean, "ci95": 0.01, "values": [mean, mean]} for metric, mean in
                       (("fid", fid), ("accuracy", 0.9), ("diversity", 6.5), ("multimodality", 2.7),
                        ("first_frame_diversity", 0.05))}
            settings = {"protocol": "matched", "model_iteration": 1000}
            if variant:
                settings.update(model_variant=variant, model_seed=seed)
            with open(os.path.join(folder, name + ".json"), "w") as f:
                json.dump({"metrics": metrics, "settings": settings}, f)

        write("real", 0.02)
        write("a2m", 0.5, "a2m", 1)
        write("a2m-seed2", 0.45, "a2m", 2)
        write("gcn", 0.3)
        write("proposed-plus", 0.35, "proposed-plus", 1)
        out = os.path.join(folder, "out.json")
        cli("ablation", "--partial", "--evaluations", folder, "--json", out)
        with open(out) as f:
            from_cli = json.load(f)
        from_python = posegen.ablation(folder, partial=True)
        self.assertEqual(from_python, from_cli)
        self.assertEqual(from_python["measured"]["a2m"]["seeds"], [1, 2])
        self.assertEqual(from_python["missing"], ["init", "proposed"])
        with self.assertRaisesRegex(posegen.Error, "init.json: missing"):
            posegen.ablation(folder)

    def test_bad_input_raises_the_clis_one_line_messages(self):
        with self.assertRaisesRegex(posegen.Error, "^/nonexistent/model"):
            posegen.Model("/nonexistent/model")
        with self.assertRaisesRegex(posegen.Error, "fly"):
            self.model.generate("fly")
        with self.assertRaisesRegex(posegen.Error, "--count: must be at least 1"):
            self.model.generate("run", 0)
        with self.assertRaisesRegex(posegen.Error, "^action: expected a name or a class index"):
            self.model.generate(1.5)
        with self.assertRaises(ValueError):  # posegen.Error is a ValueError
            self.model.generate("walk", frames=1)
        with self.assertRaisesRegex(posegen.Error, "^--temperature: must be a number in"):
            self.model.generate("walk", temperature=-1.0)
        pose = np.zeros((2, 24, 3))
        with self.assertRaisesRegex(posegen.Error, r"^pose: expected shape \(\.\.\., 24, 3\)"):
            posegen.fk(np.zeros((2, 23, 3)), np.ones(24))
        with self.assertRaisesRegex(posegen.Error, "^pose: dtype int64, expected float32 or float64"):
            posegen.fk(pose.astype(np.int64), np.ones(24))
        nan_pose = pose.copy()
        nan_pose[1, 3, 2] = np.nan
        with self.assertRaisesRegex(posegen.Error, "^pose: contains NaN or Inf"):
            posegen.fk(nan_pose, np.ones(24))
        with self.assertRaisesRegex(posegen.Error, r"^bone_lengths: expected shape \(\.\.\., 24\)"):
            posegen.fk(pose, np.ones(5))
        with self.assertRaisesRegex(posegen.Error, "^bone_lengths: shape"):
            posegen.fk(pose, np.ones((3, 24)))
        with self.assertRaisesRegex(posegen.Error, "^joints: dtype object, expected float32 or float64"):
            posegen.ik({"not": "an array"})
        with self.assertRaisesRegex(posegen.Error, "ntu99"):
            posegen.ik(pose, skeleton="ntu99")
        with self.assertRaisesRegex(posegen.Error, "^/nonexistent/data: not a directory"):
            posegen.Evaluator("/nonexistent/data", "/nonexistent/classifier.tar")

    def test_generate_releases_the_gil(self):
        # While a long generate call runs in a thread, this thread must keep running: with the GIL
        # held it would stall for the whole call.
        posegen.set_threads(1)
        try:
            worker = threading.Thread(target=lambda: self.model.generate("walk", 1500, seed=1))
            started = time.monotonic()
            worker.start()
            last, longest_stall = started, 0.0
            while worker.is_alive():
                now = time.monotonic()
                longest_stall = max(longest_stall, now - last)
                last = now
            duration = time.monotonic() - started
        finally:
            posegen.set_threads(0)
        self.assertGreater(duration, 0.2, "the call was too short to tell")
        self.assertLess(longest_stall, duration / 2)


class EvaluatorTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        shared = shared_dir()
        cls.data = os.path.join(shared, "data", "HumanAct12")
        cls.classifier = os.path.join(shared, "models", "action2motion", "action_recognition_model_humanact12.tar")
        cls.recognizer = os.path.join(REPO, "models", "recognizer", "humanact12_coarse_all_subjects")
        cls.evaluator = posegen.Evaluator(cls.data, cls.classifier, recognizer=cls.recognizer)
        cls.scratch = tempfile.TemporaryDirectory()
        # 48 motions over all 12 classes, from the bundled model.
        model = posegen.Model()
        cls.labels = np.repeat(np.arange(12), 4)
        cls.motions = np.concatenate([model.generate(int(label), 4, seed=int(label)) for label in range(12)])

    @classmethod
    def tearDownClass(cls):
        cls.scratch.cleanup()

    def cli_json(self, *arguments):
        out = os.path.join(self.scratch.name, "evaluation.json")
        cli("evaluate", "--data", self.data, "--classifier", self.classifier, "--recognizer", self.recognizer,
            "--json", out, *arguments)
        with open(out) as f:
            return json.load(f)

    def assert_same_evaluation(self, from_python, from_cli):
        for key in from_cli:
            if key not in ("seconds", "source"):
                self.assertEqual(from_python[key], from_cli[key], key)
        self.assertEqual(set(from_python), set(from_cli))

    def test_evaluate_matches_the_cli_json(self):
        motions_path = os.path.join(self.scratch.name, "motions.npy")
        labels_path = os.path.join(self.scratch.name, "labels.npy")
        np.save(motions_path, self.motions.reshape(len(self.motions), 60, 72))
        np.save(labels_path, self.labels)
        for protocol in ("matched", "a2m-uniform"):
            with self.subTest(protocol=protocol):
                from_cli = self.cli_json("--motions", motions_path, "--labels", labels_path, "--protocol", protocol,
                                         "--replications", "2", "--samples", "48", "--seed", "5")
                from_python = self.evaluator.evaluate(self.motions, self.labels, protocol=protocol, replications=2,
                                                      samples=48, seed=5)
                self.assertIn("fid_gcn", from_python["metrics"])
                self.assert_same_evaluation(from_python, from_cli)
                self.assertEqual(from_python["source"], "motions motions")

    def test_evaluate_model_matches_the_cli_json(self):
        from_cli = self.cli_json("--model", os.path.join(REPO, "models", "default"), "--replications", "2",
                                 "--samples", "40")
        self.assert_same_evaluation(self.evaluator.evaluate_model(replications=2, samples=40), from_cli)

    def test_the_readme_example(self):
        # The README assumes ../shared; $POSEGEN_SHARED may put it elsewhere.
        printed = run_example(readme_examples()[1].replace("../shared", shared_dir()))
        for metric in ("fid", "accuracy", "diversity", "multimodality"):
            self.assertIn("'%s'" % metric, printed)

    def test_ik_then_fk_reproduces_a_real_clip(self):
        name = sorted(os.listdir(self.data))[0]
        joints = np.load(os.path.join(self.data, name))  # (T, 24, 3) float64
        pose = posegen.ik(joints)
        np.testing.assert_allclose(posegen.fk(pose, posegen.bone_lengths(joints)), joints, atol=1e-9)

    def test_bad_motions_raise(self):
        nan_motions = self.motions.copy()
        nan_motions[3, 5, 7, 1] = np.nan
        with self.assertRaisesRegex(posegen.Error, "^motions: contains NaN or Inf"):
            self.evaluator.evaluate(nan_motions, self.labels)
        with self.assertRaisesRegex(posegen.Error, "^labels: 47 labels for 48 motions"):
            self.evaluator.evaluate(self.motions, self.labels[:-1])
        with self.assertRaisesRegex(posegen.Error, "^labels: dtype float64, expected integers"):
            self.evaluator.evaluate(self.motions, self.labels.astype(np.float64))
        with self.assertRaisesRegex(posegen.Error, "^labels: labels must lie in 0..11"):
            self.evaluator.evaluate(self.motions, self.labels + 1)
        with self.assertRaisesRegex(posegen.Error, r"^motions: expected shape .* got \(48, 60, 23, 3\)"):
            self.evaluator.evaluate(self.motions[:, :, :23], self.labels)
        with self.assertRaisesRegex(posegen.Error, "^--protocol"):
            self.evaluator.evaluate(self.motions, self.labels, protocol="uniform")
        with self.assertRaisesRegex(posegen.Error, "^/nonexistent.tar"):
            posegen.Evaluator(self.data, "/nonexistent.tar")


if __name__ == "__main__":
    which = sys.argv.pop(1) if len(sys.argv) > 1 else "module"
    if which == "evaluator" and shared_dir() is None:
        print("../shared not found (set POSEGEN_SHARED): skipping the evaluator tests")
        sys.exit(77)
    suite = unittest.defaultTestLoader.loadTestsFromTestCase(ModuleTest if which == "module" else EvaluatorTest)
    result = unittest.TextTestRunner(verbosity=2).run(suite)
    sys.exit(0 if result.wasSuccessful() else 1)
