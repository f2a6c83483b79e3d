"""Print, one per line, the `uv pip install` options that give uv the package sources pip is
configured with on this machine (`pip config list`: pip.conf files and PIP_* variables).

Why: scripts/setup.sh installs requirements.txt with uv, which resolves and installs the same pinned
set in well under a minute where pip takes minutes, but uv does not read pip's configuration. Where
pip is pointed at local wheel folders, mirrors or a constraints file, uv must see the same ones, or it
would pick other files (torch's CPU wheel, for one, may lie only in a local folder). Without any pip
configuration this prints nothing and uv uses PyPI, as pip would.

`--cert` prints the CA bundle pip is configured with instead (empty if none): setup.sh hands it to uv
as SSL_CERT_FILE.
"""
import shlex
import subprocess
import sys

# pip option -> uv option; each value of a multi-valued pip option (space-separated) gets its own.
OPTIONS = {
    "index-url": "--index-url",
    "extra-index-url": "--extra-index-url",
    "find-links": "--find-links",
    "constraint": "--constraint",
    "trusted-host": "--allow-insecure-host",
}
SECTIONS = (":env:", "install", "global")  # pip's precedence: PIP_* variables, then [install], then [global]


def pip_config(python: str) -> dict[str, dict[str, str]]:
    """{section: {key: value}} from `pip config list`, e.g. global.find-links='/opt/wheels'."""
    out = subprocess.run([python, "-m", "pip", "config", "list"], capture_output=True, text=True).stdout
    conf: dict[str, dict[str, str]] = {}
    for line in out.splitlines():
        name, sep, value = line.partition("=")
        section, dot, key = name.rpartition(".")
        if not sep or not dot:
            continue
        conf.setdefault(section, {})[key] = shlex.split(value)[0] if value.strip() else ""
    return conf


def effective(conf: dict[str, dict[str, str]], key: str) -> str | None:
    for section in SECTIONS:
        if key in conf.get(section, {}):
            return conf[section][key]
    return None


def uv_args(conf: dict[str, dict[str, str]]) -> list[str]:
    args = []
    for key, flag in OPTIONS.items():
        value = effective(conf, key)
        for v in (value or "").split():
            args += [flag, v]
    if effective(conf, "no-index") in ("1", "true", "yes", "on"):
        args.append("--no-index")
    # pip looks at every source for the best match; uv by default takes a package from the first
    # index that has it. This keeps the choice pip would make (e.g. a local +cpu build of torch).
    if any(a in ("--extra-index-url", "--find-links") for a in args):
        args += ["--index-strategy", "unsafe-best-match"]
    return args


def main(argv: list[str]) -> int:
    python = sys.executable
    conf = pip_config(python)
    if argv[1:2] == ["--cert"]:
        print(effective(conf, "cert") or "")
    else:
        print("\n".join(uv_args(conf)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
