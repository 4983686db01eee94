#!/usr/bin/python3
"""docs/tools/guide.py, the user guide's check (ctest docs.guide_check_fails_on_a_changed_output):
on a copy of real examples of docs/user-guide.md, the check passes; one output digit changed
makes it fail with a diff naming the example; a changed masked value (a timing) does not;
--update writes the program's output back; a `shared` example is skipped without the data,
and fails with AXISID_REQUIRE_SHARED=1. Debian's python3 only (unittest).

Environment: AXISID_BINARY (the axisid program), AXISID_SOURCE_DIR (the repository)."""

import os
import re
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

SOURCE = Path(os.environ.get("AXISID_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BINARY = os.environ.get("AXISID_BINARY", str(SOURCE / "build" / "apps" / "axisid"))
GUIDE = SOURCE / "docs" / "user-guide.md"
TOOL = SOURCE / "docs" / "tools" / "guide.py"


def example(name):
    """The marker and fenced block of one example of the real guide, as text."""
    lines = GUIDE.read_text().split("\n")
    for i, line in enumerate(lines):
        if re.match(r"<!-- guide:run id=%s[ >]" % re.escape(name), line) or \
           line.startswith("<!-- guide:run id=%s " % name):
            j = i + 2
            while not lines[j].startswith("```"):
                j += 1
            return "\n".join(lines[i:j + 1]) + "\n"
    raise AssertionError(f"no example '{name}' in {GUIDE}")


class GuideCheck(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="axisid-guide-test-")
        self.dir = Path(self.tmp.name)
        self.empty = self.dir / "no-shared"
        self.empty.mkdir()

    def tearDown(self):
        self.tmp.cleanup()

    def run_tool(self, text, *args, env=None):
        guide = self.dir / "guide.md"
        guide.write_text(text)
        r = subprocess.run([sys.executable, str(TOOL), *args, "--guide", str(guide),
                            "--binary", BINARY, "--shared", str(self.empty)],
                           capture_output=True, text=True, env=env or dict(os.environ), timeout=300)
        return r, guide.read_text()

    def test_a_changed_output_digit_fails_with_a_diff_naming_the_example(self):
        text = "# guide\n\n" + example("setup") + "\n" + example("wrist-fk")
        ok, _ = self.run_tool(text, "--check")
        self.assertEqual(ok.returncode, 0, ok.stdout + ok.stderr)
        self.assertEqual(ok.stdout, "")
        # One digit of the committed output changed: the last digit of the tip's x.
        m = re.search(r"^tip +\d+\.\d*(\d) ", text, re.M)
        self.assertIsNotNone(m, text)
        digit = m.group(1)
        changed = text[:m.start(1)] + str((int(digit) + 1) % 10) + text[m.end(1):]
        bad, after = self.run_tool(changed, "--check")
        self.assertEqual(bad.returncode, 1, bad.stdout + bad.stderr)
        self.assertIn("example 'wrist-fk' (committed)", bad.stdout)
        self.assertIn("example 'wrist-fk' (program output)", bad.stdout)
        old_line = changed[m.start():changed.index("\n", m.start())]
        new_line = text[m.start():text.index("\n", m.start())]
        self.assertIn("\n-" + old_line + "\n", bad.stdout)
        self.assertIn("\n+" + new_line + "\n", bad.stdout)
        self.assertIn("1 differ", bad.stderr)
        self.assertEqual(after, changed, "--check must not write the guide")
        # --update writes the program's output back: the original text.
        upd, written = self.run_tool(changed, "--update")
        self.assertEqual(upd.returncode, 0, upd.stderr)
        self.assertEqual(written, text)

    def test_a_masked_timing_may_differ_and_nothing_else_may(self):
        text = "# guide\n\n" + example("setup") + "\n" + example("wrist-errormap")
        self.assertIn("mask=seconds", text)
        m = re.search(r"theta5 in (\d+\.\d+) s", text)
        self.assertIsNotNone(m, text)
        timing = text[:m.start(1)] + "987.654" + text[m.end(1):]
        r, _ = self.run_tool(timing, "--check")
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        # The same line's grid size is not masked.
        grid = timing.replace("49 x 25 worst-case", "49 x 26 worst-case", 1)
        self.assertNotEqual(grid, timing)
        r, _ = self.run_tool(grid, "--check")
        self.assertEqual(r.returncode, 1, r.stdout + r.stderr)
        self.assertIn("example 'wrist-errormap'", r.stdout)

    def test_a_shared_example_is_skipped_without_the_data_unless_required(self):
        text = "# guide\n\n" + example("setup") + "\n" + example("emps")
        env = dict(os.environ)
        env.pop("AXISID_REQUIRE_SHARED", None)
        r, _ = self.run_tool(text, "--check", env=env)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn("example 'emps' skipped", r.stderr)
        env["AXISID_REQUIRE_SHARED"] = "1"
        r, _ = self.run_tool(text, "--check", env=env)
        self.assertEqual(r.returncode, 1, r.stdout + r.stderr)
        self.assertIn("AXISID_REQUIRE_SHARED=1", r.stderr)

    def test_a_failing_command_and_a_bad_marker_are_errors(self):
        text = "# guide\n\n<!-- guide:run id=bad -->\n```\n$ ./build/apps/axisid fitt\nsomething\n```\n"
        r, _ = self.run_tool(text, "--check")
        self.assertEqual(r.returncode, 1)
        self.assertIn("example 'bad'", r.stderr)
        self.assertIn("exited 2, expected 0", r.stderr)
        text = "# guide\n\n<!-- guide:run id=bad mask=minutes -->\n```\n$ true\n```\n"
        r, _ = self.run_tool(text, "--check")
        self.assertEqual(r.returncode, 1)
        self.assertIn("unknown mask 'minutes'", r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
