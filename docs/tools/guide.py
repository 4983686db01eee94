#!/usr/bin/python3
"""The user guide's examples, run from the current build: `--update` writes their outputs into
the guide, `--check` fails with a unified diff when the guide differs from what the program
prints. Debian's python3 only, no other package.

Markers (docs/user-guide.md, section "How this guide is kept true"):

    <!-- guide:run id=NAME [shared] [mask=M1,M2] [exit=N] [head=N] [tail=N] [keep="REGEX"] -->
    ```
    $ ./build/apps/axisid ... \\
        ...
    output lines
    ```

(The marker and its block may be indented alike, inside a list item.) The fenced block right
after the marker holds one or more commands (lines starting with `$ `,
continued by a trailing backslash), each followed by its output. Only the outputs are written;
the commands are run exactly as shown, one bash each, in document order, in a private temporary
copy of the repository root (removed afterwards), so that runs never meet and nothing lands in
the repository:

  - `datasets` is a link to the repository's datasets/ and `build/apps/axisid` a link to the
    program under test (--binary), so `./build/apps/axisid` and the data paths are the ones a
    user types at the repository root; nothing in a command is substituted;
  - `../shared` is a link to the shared data folder (--shared, default <repo>/../shared);
  - the outputs go where the commands say (the guide uses `ug/`, made by its first example).

The output is what a terminal shows: stdout and stderr of the command in the order printed (the
command runs on a pseudo-terminal). Options of a marker, each applying to every command of the
block, or to its k-th command (1-based) when written `k:option=value`:

  shared      the example reads ../shared/datasets/emps: without that data it is skipped (said so
              on stderr), and with AXISID_REQUIRE_SHARED=1 that is a failure, as in the C++ tests
  exit=N      the exit code the command must end with (default 0)
  head=N, tail=N, keep="REGEX"
              show only the first N, the last N lines and the lines matching REGEX; each run of
              left-out lines is written as one line `...`
  mask=NAMES  values that change from run to run (see MASKS below): compared as placeholders, so
              the committed text keeps the numbers of the run that wrote it

Masks are the only exceptions to an exact comparison. `--update` leaves a block alone when it
already matches (masks included), so rerunning it does not churn timings.
"""

import argparse
import difflib
import os
import pty
import re
import select
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Run-dependent values. Each mask is a regex whose groups are the varying parts.
MASKS = {
    # wall-clock seconds in text: "0.51 s (converged", ", 0.070 s, converged", "in 0.060 s",
    # "cvode integrator, 0.310 s ->", "4 s in 0.173 s"
    "seconds": re.compile(r"(?:, |\bin )(\d+(?:\.\d+)?) s\b"),
    # wall-clock seconds in JSON: "seconds": 0.16, "wall_seconds":0.2
    "json-seconds": re.compile(r'"(?:wall_)?seconds": ?(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)'),
    # speed against real time: "(23x real time)", "real_time_factor":23.1
    "realtime": re.compile(r"\((\d+(?:\.\d+)?)x real time\)|\"real_time_factor\": ?(\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"),
    # dates and times (ISO 8601)
    "date": re.compile(r"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(?:\.\d+)?(?:Z|[+-]\d\d:?\d\d)?)"),
}

MARKER = re.compile(r"^( *)<!-- guide:run (.*?) ?-->\s*$")
SHARED_DATA = "datasets/emps"


class GuideError(Exception):
    pass


class Example:
    def __init__(self, name, options, first, last, commands, source, indent=""):
        self.name = name
        self.indent = indent    # a block inside a list item is indented like the item's text
        self.options = options  # {(index or None, key): value}
        self.first = first      # index of the opening fence line
        self.last = last        # index of the closing fence line
        self.commands = commands  # [(command lines, output lines, blank line before)]
        self.source = source

    def option(self, key, k, default=None):
        return self.options.get((k, key), self.options.get((None, key), default))


def parse_marker(text, where):
    opts = {}
    name = None
    try:
        words = shlex.split(text)
    except ValueError as e:
        raise GuideError(f"{where}: guide:run marker: {e}")
    for w in words:
        key, _, value = w.partition("=")
        index = None
        m = re.fullmatch(r"(\d+):(.+)", key)
        if m:
            index, key = int(m.group(1)), m.group(2)
        if key == "id":
            name = value
        elif key == "shared":
            opts[(None, "shared")] = True
        elif key in ("exit", "head", "tail"):
            if not value.isdigit():
                raise GuideError(f"{where}: guide:run marker: {key} needs a number, got '{value}'")
            opts[(index, key)] = int(value)
        elif key == "keep":
            try:
                opts[(index, key)] = re.compile(value)
            except re.error as e:
                raise GuideError(f"{where}: guide:run marker: keep: {e}")
        elif key == "mask":
            names = value.split(",")
            for n in names:
                if n not in MASKS:
                    raise GuideError(f"{where}: guide:run marker: unknown mask '{n}' "
                                     f"(valid: {', '.join(MASKS)})")
            opts[(index, key)] = names
        else:
            raise GuideError(f"{where}: guide:run marker: unknown option '{key}' (valid: id, "
                             "shared, exit, head, tail, keep, mask)")
    if not name:
        raise GuideError(f"{where}: guide:run marker without id=")
    return name, opts


def parse(path):
    lines = path.read_text().split("\n")
    examples = []
    i = 0
    while i < len(lines):
        m = MARKER.match(lines[i])
        if not m:
            i += 1
            continue
        where = f"{path}:{i + 1}"
        indent = m.group(1)
        name, opts = parse_marker(m.group(2), where)
        if any(e.name == name for e in examples):
            raise GuideError(f"{where}: example id '{name}' is used twice")
        if i + 1 >= len(lines) or not lines[i + 1].startswith(indent + "```"):
            raise GuideError(f"{where}: example '{name}': the marker must be followed by a ``` block")
        first = i + 1
        j = first + 1
        while j < len(lines) and not lines[j].startswith(indent + "```"):
            j += 1
        if j >= len(lines):
            raise GuideError(f"{where}: example '{name}': the ``` block is not closed")
        commands = []
        k = first + 1
        blank = False
        while k < j:
            line = lines[k][len(indent):] if lines[k].startswith(indent) else lines[k].lstrip(" ")
            if line.startswith("$ "):
                cmd = [line]
                while cmd[-1].endswith("\\") and k + 1 < j:
                    k += 1
                    cmd.append(lines[k][len(indent):])
                commands.append((cmd, [], blank))
                blank = False
            elif not commands:
                if line.strip():
                    raise GuideError(f"{path}:{k + 1}: example '{name}': the block must start "
                                     "with a command ('$ ...')")
            else:
                commands[-1][1].append(line)
            k += 1
        for idx, (cmd, out, _) in enumerate(commands):
            # a blank line before the next command is layout, not output
            if out and not out[-1].strip() and idx + 1 < len(commands):
                out.pop()
                commands[idx + 1] = (commands[idx + 1][0], commands[idx + 1][1], True)
        if not commands:
            raise GuideError(f"{where}: example '{name}': no command in its block")
        examples.append(Example(name, opts, first, j, commands, where, indent))
        i = j + 1
    return lines, examples


def run_on_pty(argv, cwd, env, timeout):
    """Runs argv with stdout and stderr on one pseudo-terminal, as a user's shell shows them."""
    master, slave = pty.openpty()
    try:
        proc = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=slave,
                                stderr=slave, close_fds=True, start_new_session=True)
    finally:
        os.close(slave)
    chunks = []
    try:
        while True:
            ready, _, _ = select.select([master], [], [], timeout)
            if not ready:
                proc.kill()
                proc.wait()
                raise GuideError(f"timed out after {timeout} s: {' '.join(argv)}")
            try:
                data = os.read(master, 65536)
            except OSError:  # EIO: every writer has closed the terminal
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(master)
    code = proc.wait()
    text = b"".join(chunks).decode("utf-8", errors="replace").replace("\r\n", "\n")
    return code, text


def select_lines(lines, head, tail, keep):
    if head is None and tail is None and keep is None:
        return lines
    n = len(lines)
    shown = [False] * n
    for i in range(n):
        if head is not None and i < head:
            shown[i] = True
        if tail is not None and i >= n - tail:
            shown[i] = True
        if keep is not None and keep.search(lines[i]):
            shown[i] = True
    out = []
    for i in range(n):
        if shown[i]:
            out.append(lines[i])
        elif i == 0 or shown[i - 1]:
            out.append("...")
    return out


def masked(lines, names):
    if not names:
        return list(lines)
    result = []
    for line in lines:
        for n in names:
            def repl(m, n=n):
                s = m.group(0)
                base = m.start(0)
                # replace the groups from the right so that offsets stay valid
                for g in range(len(m.groups()), 0, -1):
                    if m.group(g) is not None:
                        a, b = m.start(g) - base, m.end(g) - base
                        s = s[:a] + "<" + n + ">" + s[b:]
                return s
            line = MASKS[n].sub(repl, line)
        result.append(line)
    return result


class Runner:
    def __init__(self, repo, binary, shared, timeout):
        self.root = Path(tempfile.mkdtemp(prefix="axisid-guide-"))
        self.work = self.root / "repo"
        (self.work / "build" / "apps").mkdir(parents=True)
        (self.work / "datasets").symlink_to(repo / "datasets")
        (self.work / "build" / "apps" / "axisid").symlink_to(binary)
        (self.root / "shared").symlink_to(shared)
        self.has_shared = (shared / SHARED_DATA).is_dir()
        self.timeout = timeout
        self.env = dict(os.environ, LC_ALL="C.UTF-8", TZ="UTC", COLUMNS="100")

    def close(self):
        shutil.rmtree(self.root, ignore_errors=True)

    def run(self, ex):
        """The output lines of every command of the example, as they would be written."""
        outs = []
        for k, (cmd, _, _) in enumerate(ex.commands, start=1):
            text = "\n".join(cmd)[2:]
            text = re.sub(r"\\\n\s*", " ", text)
            code, out = run_on_pty(["/bin/bash", "-c", text], self.work, self.env, self.timeout)
            lines = out.split("\n")
            while lines and not lines[-1].strip():
                lines.pop()
            lines = [line.rstrip() for line in lines]
            want = ex.option("exit", k, 0)
            if code != want:
                raise GuideError(f"example '{ex.name}' ({ex.source}): command {k} exited {code}, "
                                 f"expected {want}:\n  $ {text}\n" +
                                 "\n".join("  " + line for line in lines[-20:]))
            outs.append(select_lines(lines, ex.option("head", k), ex.option("tail", k),
                                     ex.option("keep", k)))
        return outs


def render(ex, outs):
    block = []
    for (cmd, _, blank), out in zip(ex.commands, outs):
        if blank:
            block.append("")
        block.extend(cmd)
        block.extend(out)
    return [ex.indent + line if line else line for line in block]


def main():
    here = Path(__file__).resolve()
    repo = here.parents[2]
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true",
                      help="exit 1 with a unified diff when an output differs from the guide")
    mode.add_argument("--update", action="store_true", help="write the outputs into the guide")
    ap.add_argument("--guide", type=Path, default=repo / "docs" / "user-guide.md",
                    help="the markdown file (default: docs/user-guide.md)")
    ap.add_argument("--binary", type=Path, default=repo / "build" / "apps" / "axisid",
                    help="the axisid program (default: build/apps/axisid)")
    ap.add_argument("--shared", type=Path, default=repo.parent / "shared",
                    help="the shared data folder that ../shared stands for (default: <repo>/../shared)")
    ap.add_argument("--only", action="append", default=[], metavar="ID",
                    help="compare or update only this example (repeatable); the examples before "
                         "it run too, since later ones read what earlier ones wrote")
    ap.add_argument("--verbose", action="store_true", help="print each example's wall time")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per command (default 120)")
    args = ap.parse_args()

    prog = "guide.py"
    binary = args.binary.resolve()
    if not binary.is_file() or not os.access(binary, os.X_OK):
        print(f"{prog}: error: {args.binary}: no axisid program there (build it first)", file=sys.stderr)
        return 2
    try:
        lines, examples = parse(args.guide)
    except (GuideError, OSError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 1
    unknown = [o for o in args.only if o not in {e.name for e in examples}]
    if unknown:
        print(f"{prog}: error: --only: no example '{unknown[0]}' in {args.guide}", file=sys.stderr)
        return 2
    require_shared = os.environ.get("AXISID_REQUIRE_SHARED") == "1"
    runner = Runner(repo, binary, args.shared.resolve(), args.timeout)
    diffs, skipped, failures, changed, compared = [], [], [], 0, 0
    last = max((i for i, e in enumerate(examples) if e.name in args.only), default=len(examples) - 1)
    try:
        for ex in examples[:last + 1]:
            wanted = not args.only or ex.name in args.only
            if ex.option("shared", None) and not runner.has_shared:
                if not wanted:
                    continue
                msg = f"example '{ex.name}' skipped: {args.shared / SHARED_DATA} is absent"
                if require_shared:
                    failures.append(msg + " (AXISID_REQUIRE_SHARED=1)")
                else:
                    skipped.append(msg)
                continue
            t0 = time.monotonic()
            try:
                outs = runner.run(ex)
            except GuideError as e:
                failures.append(str(e))
                continue
            if args.verbose:
                print(f"{prog}: example '{ex.name}': {time.monotonic() - t0:.1f} s", file=sys.stderr)
            if not wanted:
                continue
            compared += 1
            old = lines[ex.first + 1:ex.last]
            new = render(ex, outs)
            same = all(masked(o, ex.option("mask", k)) == masked(n, ex.option("mask", k))
                       for k, ((_, o, _), n) in enumerate(zip(ex.commands, outs), start=1))
            if same:
                continue
            if args.update:
                ex.new_block = new
                changed += 1
            else:
                diffs.append("".join(difflib.unified_diff(
                    [x + "\n" for x in old], [x + "\n" for x in new],
                    fromfile=f"{args.guide} example '{ex.name}' (committed)",
                    tofile=f"{args.guide} example '{ex.name}' (program output)",
                    lineterm="\n")))
    finally:
        runner.close()

    if args.update and changed:
        out = []
        prev = 0
        for ex in examples:
            if hasattr(ex, "new_block"):
                out.extend(lines[prev:ex.first + 1])
                out.extend(ex.new_block)
                prev = ex.last
        out.extend(lines[prev:])
        tmp = args.guide.with_name("." + args.guide.name + ".tmp")
        tmp.write_text("\n".join(out))
        os.replace(tmp, args.guide)
    for s in skipped:
        print(f"{prog}: {s}", file=sys.stderr)
    for f in failures:
        print(f"{prog}: error: {f}", file=sys.stderr)
    for d in diffs:
        sys.stdout.write(d)
    if args.update:
        print(f"{prog}: {compared} example{'' if compared == 1 else 's'} run, {changed} updated, {len(skipped)} skipped, "
              f"{len(failures)} failed", file=sys.stderr)
    else:
        print(f"{prog}: {compared} example{'' if compared == 1 else 's'} run, {len(diffs)} differ, {len(skipped)} skipped, "
              f"{len(failures)} failed" + ("; run `make guide` to write the program's outputs "
                                           "into the guide" if diffs else ""), file=sys.stderr)
    return 1 if diffs or failures else 0


if __name__ == "__main__":
    sys.exit(main())
