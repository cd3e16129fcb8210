#!/usr/bin/python3
"""The generator accepts the nominal parameter set and rejects physically inconsistent ones."""
import argparse
import copy
import json
import os
import subprocess
import sys
import unittest

ARGS = None


def run_generator(params, tmp, name):
    path = os.path.join(tmp, name + ".json")
    with open(path, "w", encoding="utf-8") as f:
        json.dump(params, f)
    return subprocess.run(["/usr/bin/python3", ARGS.generator, "--check-only", "--params", path],
                          capture_output=True, text=True)


class GeneratorValidation(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        with open(ARGS.params, encoding="utf-8") as f:
            cls.nominal = json.load(f)
        os.makedirs(ARGS.tmp, exist_ok=True)

    def variant(self, edit):
        p = copy.deepcopy(self.nominal)
        edit(p)
        return p

    def assert_rejected(self, params, name, words):
        r = run_generator(params, ARGS.tmp, name)
        self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
        for w in words:
            self.assertIn(w, r.stderr)

    def test_nominal_is_accepted(self):
        r = run_generator(self.nominal, ARGS.tmp, "nominal")
        self.assertEqual(r.returncode, 0, r.stderr)

    def test_negative_mass(self):
        p = self.variant(lambda p: p["links"][2].update(mass=-2.35))
        self.assert_rejected(p, "negative_mass", ["link3", "mass must be positive"])

    def test_zero_mass(self):
        p = self.variant(lambda p: p["links"][6].update(mass=0.0))
        self.assert_rejected(p, "zero_mass", ["link7", "mass must be positive"])

    def test_inertia_not_positive_definite(self):
        def edit(p):
            p["links"][1]["inertia_about_com"]["zz"] = -0.001
        self.assert_rejected(self.variant(edit), "not_pd", ["link2", "not positive definite"])

    def test_inertia_indefinite_through_products(self):
        def edit(p):
            # Positive diagonal but a large product of inertia: one negative principal moment.
            p["links"][4]["inertia_about_com"]["xy"] = 0.01
        self.assert_rejected(self.variant(edit), "indefinite", ["link5", "not positive definite"])

    def test_triangle_inequality(self):
        def edit(p):
            ic = p["links"][0]["inertia_about_com"]
            ic.update(xx=0.001, yy=0.001, zz=0.005)  # 0.001 + 0.001 < 0.005
        self.assert_rejected(self.variant(edit), "triangle", ["link1", "triangle inequality"])


def main():
    global ARGS
    ap = argparse.ArgumentParser()
    ap.add_argument("--generator", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--tmp", required=True)
    ARGS, rest = ap.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)


if __name__ == "__main__":
    main()
