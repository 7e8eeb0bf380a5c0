#!/usr/bin/env python3
"""Checks that modgraph.py finds the import circles house.py refuses: between the files of one
folder, between folders, through a folder's re-export, and not through test code or comments."""

import pathlib
import sys
import tempfile
import unittest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import modgraph  # noqa: E402


def crate(files: dict) -> modgraph.Crate:
    root = pathlib.Path(tempfile.mkdtemp())
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return modgraph.Crate(root)


class Circles(unittest.TestCase):
    def test_two_files_of_one_folder(self):
        c = crate({
            "lib.rs": "pub mod sweep;\n",
            "sweep/mod.rs": "mod design;\nmod rows;\n",
            "sweep/design.rs": "fn f() { super::rows::text_cell(\"x\"); }\n",
            "sweep/rows.rs": "use super::design::Trial;\n",
        })
        found, _ = modgraph.circles(c)
        self.assertEqual(found, [(("sweep",), ["design", "rows", "design"])])

    def test_three_files_through_a_subfolder(self):
        c = crate({
            "lib.rs": "mod sweep;\n",
            "sweep/mod.rs": "mod folder;\nmod report;\nmod summary;\n",
            "sweep/folder.rs": "use super::report::picture_names;\n",
            "sweep/report.rs": "use super::summary::Rows;\n",
            "sweep/summary/mod.rs": "mod limits;\nfn f() { super::report::axis_label(\"a\"); }\n",
            "sweep/summary/limits.rs": "use crate::sweep::folder::Manifest;\n",
        })
        found, _ = modgraph.circles(c)
        self.assertEqual(len(found), 1)
        folder, cycle = found[0]
        self.assertEqual(folder, ("sweep",))
        self.assertEqual(set(cycle), {"folder", "report", "summary"})

    def test_folders_through_a_reexport(self):
        c = crate({
            "lib.rs": "mod link;\nmod scene;\nmod sim;\n",
            "link/mod.rs": "mod config;\n",
            "link/config.rs": "use crate::scene::Scene;\n",
            "scene/mod.rs": "pub use crate::sim::Spec;\npub struct Scene;\n",
            "sim/mod.rs": "pub struct Spec;\npub link: Option<crate::link::Handle>,\n",
        })
        found, _ = modgraph.circles(c)
        self.assertEqual(found, [((), ["link", "scene", "sim", "link"])])

    def test_no_circle_through_tests_comments_or_strings(self):
        c = crate({
            "lib.rs": "mod a;\nmod b;\n",
            "a.rs": "use crate::b::X;\n",
            "b.rs": "// crate::a::Y\nconst S: &str = \"crate::a::Y\";\n"
                    "#[cfg(test)]\nmod tests {\n    use crate::a::Y;\n}\n",
        })
        found, edges = modgraph.circles(c)
        self.assertEqual(found, [])
        self.assertEqual(edges, {(("a",), ("b",))})


if __name__ == "__main__":
    unittest.main()
