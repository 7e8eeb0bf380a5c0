"""Cases for .ci/drift.py: each drift it is there to catch, and prose it must let be."""

import pathlib
import sys
import unittest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import drift  # noqa: E402

COLUMNS = {"t", "alpha_meas", "beta_meas", "x_O"}
PLANTS = {"rapier", "rapier-rigid", "exact", "paper"}


class Columns(unittest.TestCase):
    def test_a_column_that_is_not_there_is_named(self):
        page = "The host records the CSV's `alpha_meas` and\n`kp_alpha` columns.\n"
        self.assertEqual(drift.unknown_columns(page, COLUMNS), ["kp_alpha"])

    def test_other_names_near_the_csv_are_let_be(self):
        page = (
            "`run` keeps the CSV rows written so far. trials.csv has a `seed` column.\n\n"
            "```\ncolumns `nope`\n```\nThe position (CSV columns `x_O`).\n"
        )
        self.assertEqual(drift.unknown_columns(page, COLUMNS), [])


class Plants(unittest.TestCase):
    def test_a_plant_left_out_and_one_that_is_none_are_named(self):
        doc = '    Args:\n        plant: ``"rapier"``, ``"exact"`` or\n            ``"bullet"`` instead.\n        csv: a path.\n'
        self.assertEqual(
            drift.plant_drift(doc, PLANTS),
            ["line 2: 'bullet' is no plant", "line 2: leaves out 'paper'", "line 2: leaves out 'rapier-rigid'"],
        )

    def test_every_plant_named_passes(self):
        doc = '        plant: ``"rapier"``, ``"rapier-rigid"``, ``"exact"`` or ``"paper"``.\n'
        self.assertEqual(drift.plant_drift(doc, PLANTS), [])

    def test_the_sources_are_read(self):
        root = pathlib.Path(__file__).resolve().parent.parent
        self.assertEqual(drift.plant_names((root / "src/plant/mod.rs").read_text()), PLANTS)
        self.assertIn("alpha_meas", drift.csv_columns((root / "src/record/csv.rs").read_text()))


if __name__ == "__main__":
    unittest.main()
