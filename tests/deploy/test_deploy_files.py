"""The deployment files name only commands, options and files that exist.

Docker and systemd do not run here, so every command line in deploy/ (systemd ExecStart,
Dockerfile ENTRYPOINT/CMD, compose commands, the guide's shell blocks) is parsed with the real
``graspbo`` argument parser, every file they name is traced to the repository file it is made
from, and every Zenoh config is loaded by Zenoh itself.
"""

from __future__ import annotations

import argparse
import re
import shlex
import tomllib
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path, PurePosixPath

import pytest
import yaml
from deploy.deployment import DEPLOY, REPO

SYSTEMD = DEPLOY / "systemd"
DOCKER = DEPLOY / "docker"
GUIDE = DEPLOY / "README.md"
WORKER_MODULE = "graspbo_worker.service"
# Where the guide installs things on a host, and the repository files they are copies of.
HOST_COPIES = {
    "/etc/graspbo/": DEPLOY / "etc" / "graspbo",
    "/opt/graspbo/assets": REPO / "assets",
    "/opt/graspbo/deploy/": DEPLOY,
}


@cache
def parser() -> argparse.ArgumentParser:
    from graspbo.cli import build_parser

    return build_parser()


@cache
def worker_module_parser() -> argparse.ArgumentParser:
    from graspbo_worker.service import add_arguments

    p = argparse.ArgumentParser(prog=f"python -m {WORKER_MODULE}")
    add_arguments(p)
    return p


def parse(argp: argparse.ArgumentParser, argv: list[str], where: str) -> argparse.Namespace:
    try:
        return argp.parse_args(argv)
    except SystemExit:
        pytest.fail(f"{where}: `{argp.prog} {shlex.join(argv)}` is not a valid command line")


def parse_command(argv: list[str], where: str) -> tuple[str, argparse.Namespace]:
    """The graspbo subcommand an argv runs, parsed; fails on any other program or option."""
    program = PurePosixPath(argv[0]).name
    if program == "graspbo":
        args = parse(parser(), argv[1:], where)
        return args.command, args
    if re.fullmatch(r"python(3(\.\d+)?)?", program) and argv[1:3] == ["-m", WORKER_MODULE]:
        parse(worker_module_parser(), argv[3:], where)
        return "worker", parse(parser(), ["worker", *argv[3:]], where)
    pytest.fail(f"{where}: runs {argv[0]!r}, which is neither graspbo nor {WORKER_MODULE}")


def absolute_paths(argv: list[str]) -> list[str]:
    return [a for a in argv[1:] if a.startswith("/")]


def host_copy(path: str) -> Path | None:
    for prefix, source in HOST_COPIES.items():
        if path == prefix.rstrip("/") or path.startswith(prefix):
            return source / path[len(prefix) :].lstrip("/")
    return None


# ----------------------------------------------------------------- Zenoh configs
CONFIGS = sorted(DEPLOY.rglob("*.json5"))
ROLE_MODE = {"router": "router", "worker": "client", "optimizer": "client"}


def test_deploy_ships_a_zenoh_config_for_every_role_in_both_modes() -> None:
    names = {str(p.relative_to(DEPLOY)) for p in CONFIGS}
    for role in ROLE_MODE:
        assert f"etc/graspbo/{role}.json5" in names
        assert f"secure/{role}.json5" in names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(DEPLOY)))
def test_every_json5_config_loads_in_zenoh(path: Path) -> None:
    import zenoh

    zenoh.Config.from_file(str(path))


@pytest.mark.parametrize("role", sorted(ROLE_MODE))
def test_the_plain_configs_load_through_graspbo_with_its_settings_on_top(role: str) -> None:
    import json

    from graspbo_common.zenoh_config import session_config

    mode = ROLE_MODE[role]
    path = DEPLOY / "etc" / "graspbo" / f"{role}.json5"
    config = session_config(mode, config_file=path)  # type: ignore[arg-type]
    assert json.loads(config.get_json("mode")) == mode
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    # No endpoint in the file: graspbo falls back to loopback, never Zenoh's tcp/[::]:7447.
    key = "listen/endpoints" if mode == "router" else "connect/endpoints"
    assert json.loads(config.get_json(key)) == ["tcp/127.0.0.1:7447"]


def test_secure_configs_name_certificates_only_by_placeholder_paths() -> None:
    import json

    import zenoh
    from graspbo_common.zenoh_config import FILE_SETTINGS

    for role in ROLE_MODE:
        config = zenoh.Config.from_file(str(DEPLOY / "secure" / f"{role}.json5"))
        named = [json.loads(config.get_json(s)) for s in FILE_SETTINGS]
        named = [n for n in named if n is not None]
        assert named, role
        assert all(n.startswith("/etc/graspbo/tls/") for n in named), named


Grant = tuple[str, str, str, str]  # (user, flow, message, key expression)


def _grants_of_the_router_acl() -> set[Grant]:
    """What deploy/secure/router.json5 allows, as Zenoh itself reads the file."""
    import json

    import zenoh

    config = zenoh.Config.from_file(str(DEPLOY / "secure" / "router.json5"))
    acl = json.loads(config.get_json("access_control"))
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    users = {s["id"]: s["usernames"] for s in acl["subjects"]}
    grants: set[Grant] = set()
    for policy in acl["policies"]:
        for rule in (rules[r] for r in policy["rules"]):
            assert rule["permission"] == "allow", rule["id"]
            grants.update(
                (user, flow, message, key)
                for subject in policy["subjects"]
                for user in users[subject]
                for flow in rule["flows"]
                for message in rule["messages"]
                for key in rule["key_exprs"]
            )
    return grants


def _grants_of_the_guides_table() -> set[Grant]:
    """What the table in deploy/README.md ("What is enforced") says each role may do."""
    text = (DEPLOY / "README.md").read_text()
    section = text[text.index("### What is enforced") : text.index("### Limits")]
    rows = [line.strip() for line in section.splitlines() if line.strip().startswith("| `")]
    assert rows, "no access-control table in deploy/README.md"
    grants: set[Grant] = set()
    for row in rows:
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        role, sends, receives, key = (re.findall(r"`([^`]+)`", cell) for cell in cells[:4])
        assert len(role) == 1 and len(key) == 1, row
        grants.update((role[0], "ingress", m, key[0]) for m in sends)
        grants.update((role[0], "egress", m, key[0]) for m in receives)
    return grants


def test_the_guides_access_control_table_is_the_routers_acl() -> None:
    acl, guide = _grants_of_the_router_acl(), _grants_of_the_guides_table()
    assert not acl - guide, f"the ACL allows what deploy/README.md does not say: {acl - guide}"
    assert not guide - acl, f"deploy/README.md says what the ACL does not allow: {guide - acl}"


def test_no_private_key_or_real_password_is_committed_under_deploy() -> None:
    for path in DEPLOY.rglob("*"):
        if path.is_file():
            text = path.read_text(errors="replace")
            assert "PRIVATE KEY-----" not in text, path
            for password in re.findall(r'password:\s*"([^"]*)"', text):
                assert password.startswith("CHANGE-ME"), (path, password)


# ----------------------------------------------------------------------- systemd
@dataclass
class Unit:
    path: Path
    keys: dict[str, list[str]] = field(default_factory=dict)

    def get(self, key: str) -> list[str]:
        return self.keys.get(key, [])


def read_unit(path: Path) -> Unit:
    unit = Unit(path)
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if line and not line.startswith(("#", ";", "[")):
            key, _, value = line.partition("=")
            unit.keys.setdefault(key.strip(), []).append(value.strip())
    return unit


def read_env_file(path: Path) -> dict[str, str]:
    env = {}
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if line and not line.startswith("#"):
            key, sep, value = line.partition("=")
            assert sep and re.fullmatch(r"[A-Z_][A-Z0-9_]*", key), f"{path}: bad line {line!r}"
            env[key] = value
    return env


def expand_exec(line: str, env: dict[str, str], where: str) -> list[str]:
    """systemd's ExecStart expansion: ``$VAR`` splits into words, ``${VAR}`` stays one word."""
    out: list[str] = []
    for word in shlex.split(line.replace("%i", "1").replace("%H", "host1")):
        token = word
        bare = re.fullmatch(r"\$([A-Z_][A-Z0-9_]*)", token)
        if bare:
            name = bare.group(1)
            assert name in env, f"{where}: ${name} is not set in its EnvironmentFile"
            out.extend(env[name].split())
            continue
        for name in re.findall(r"\$\{([A-Z_][A-Z0-9_]*)\}", token):
            assert env.get(name), f"{where}: ${{{name}}} is not set in its EnvironmentFile"
            token = token.replace(f"${{{name}}}", env[name])
        assert "$" not in token and "%" not in token, f"{where}: unexpanded {token!r}"
        out.append(token)
    return out


UNITS = sorted(SYSTEMD.glob("*.service"))


def test_there_is_a_unit_for_the_router_the_workers_and_the_optimiser() -> None:
    commands = set()
    for path in UNITS:
        unit = read_unit(path)
        env: dict[str, str] = {}
        for env_file in unit.get("EnvironmentFile"):
            env.update(read_env_file(host_copy(env_file)))  # type: ignore[arg-type]
        command, _ = parse_command(expand_exec(unit.get("ExecStart")[0], env, path.name), path.name)
        commands.add(command)
    assert commands == {"router", "worker", "optimizer"}


@pytest.mark.parametrize("path", UNITS, ids=lambda p: p.name)
def test_unit_commands_parse_and_every_file_they_name_is_installed_from_the_repo(
    path: Path,
) -> None:
    unit = read_unit(path)
    env: dict[str, str] = {}
    for env_file in unit.get("EnvironmentFile"):
        source = host_copy(env_file)
        assert source is not None and source.is_file(), f"{path.name}: no repo file for {env_file}"
        env.update(read_env_file(source))
    for doc in unit.get("Documentation"):
        source = host_copy(doc.removeprefix("file://"))
        assert source is not None and source.is_file(), f"{path.name}: {doc}"
    (exec_start,) = unit.get("ExecStart")
    argv = expand_exec(exec_start, env, path.name)
    command, args = parse_command(argv, path.name)
    assert args.zenoh_config is not None, f"{path.name} does not pass --zenoh-config"
    state_dirs = [f"/var/lib/{d}" for d in unit.get("StateDirectory")]
    for p in [argv[0], *absolute_paths(argv), *unit.get("WorkingDirectory")]:
        if p == "/opt/graspbo/bin/graspbo":
            scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
            assert "graspbo" in scripts
        elif p == "/opt/graspbo/bin/python":
            continue  # the venv's interpreter; the guide makes /opt/graspbo a venv
        elif any(p == d or p.startswith(d + "/") for d in state_dirs):
            continue  # systemd creates StateDirectory= for the unit's user
        else:
            source = host_copy(p)
            assert source is not None, f"{path.name}: {p} is not installed from the repo"
            assert source.exists(), f"{path.name}: {p} is a copy of {source}, which is missing"
    if command == "worker":
        assets = host_copy(args.assets.as_posix()) if args.assets else None
        assert assets is not None and (assets / "manifest.json").is_file(), path.name
    if command in ("worker", "optimizer"):
        assert args.connect, f"{path.name} does not say where the router is"


def test_env_files_set_only_what_the_units_use() -> None:
    used: set[str] = set()
    for path in UNITS:
        used.update(re.findall(r"\$\{?([A-Z_][A-Z0-9_]*)", read_unit(path).get("ExecStart")[0]))
    for env_file in (DEPLOY / "etc" / "graspbo").glob("*.env"):
        for name in read_env_file(env_file):
            assert name in used or name.endswith("_NUM_THREADS"), f"{env_file.name}: {name}"


# ----------------------------------------------------------------------- Docker
@dataclass
class Image:
    dockerfile: Path
    base: str = ""
    copies: dict[str, str] = field(default_factory=dict)  # destination -> repo path
    installs: list[list[str]] = field(default_factory=list)  # pip install argv
    entrypoint: list[str] = field(default_factory=list)
    cmd: list[str] = field(default_factory=list)


def dockerfile_instructions(path: Path) -> list[tuple[str, str]]:
    text = re.sub(r"\\\n", " ", path.read_text())
    out = []
    for raw in text.splitlines():
        line = raw.strip()
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.append((word.upper(), rest.strip()))
    return out


def dockerignore_allows(path: Path, repo_path: str) -> bool:
    ignore = path.with_name(path.name + ".dockerignore")
    if not ignore.exists():
        return True
    lines = [x.strip() for x in ignore.read_text().splitlines() if x.strip()]
    lines = [x for x in lines if not x.startswith("#")]
    assert lines[0] == "*", f"{ignore.name}: expected an allow-list starting with '*'"
    allowed = [x[1:] for x in lines if x.startswith("!")]
    return any(repo_path == a or repo_path.startswith(a + "/") for a in allowed)


@cache
def read_image(path: Path) -> Image:
    import json

    image = Image(path)
    workdir = PurePosixPath("/")
    for word, rest in dockerfile_instructions(path):
        if word == "FROM":
            image.base = rest
        elif word == "WORKDIR":
            workdir = workdir / rest
        elif word == "COPY":
            *sources, dst = shlex.split(rest)
            for src in sources:
                assert (REPO / src).exists(), f"{path.name}: COPY {src}: not in the repo"
                assert dockerignore_allows(path, src), f"{path.name}: COPY {src} is ignored"
                into = workdir / dst / src if len(sources) > 1 else workdir / dst
                image.copies[str(into)] = src
        elif word == "RUN":
            for part in rest.split("&&"):
                argv = shlex.split(part)
                if argv[:2] == ["pip", "install"]:
                    image.installs.append(argv[2:])
        elif word == "ENTRYPOINT":
            image.entrypoint = json.loads(rest)
        elif word == "CMD":
            image.cmd = json.loads(rest)
    return image


def installed_packages(image: Image, no_deps: bool) -> set[str]:
    """Repository folders an image pip-installs (with or without their dependencies)."""
    out = set()
    for argv in image.installs:
        if ("--no-deps" in argv) != no_deps:
            continue
        for arg in argv:
            if not arg.startswith("-"):
                src = image.copies.get(str(PurePosixPath("/src") / arg))
                folder = "." if arg == "." else src
                assert folder is not None, f"{image.dockerfile.name}: installs {arg} never copied"
                assert (REPO / folder / "pyproject.toml").is_file(), folder
                out.add(folder)
    return out


def image_paths_exist(image: Image, argv: list[str], where: str, extra: set[str]) -> None:
    for p in absolute_paths(argv):
        assert p in image.copies or p in extra, f"{where}: {p} is not in the image"


def test_the_worker_image_installs_the_worker_and_nothing_of_the_optimiser() -> None:
    image = read_image(DOCKER / "worker.Dockerfile")
    assert installed_packages(image, no_deps=False) == {"common", "services/worker"}
    assert installed_packages(image, no_deps=True) == set()
    assert not any("optimizer" in src for src in image.copies.values())
    assert image.base.startswith("python:3.11")  # PyBullet's only Linux wheel is cp311
    command, _ = parse_command(image.entrypoint + image.cmd, "worker.Dockerfile")
    assert command == "worker"
    image_paths_exist(image, image.entrypoint + image.cmd, "worker.Dockerfile", set())
    assert "/opt/graspbo/assets" in image.copies  # found through GRASPBO_ASSETS
    assert "GRASPBO_ASSETS=/opt/graspbo/assets" in (DOCKER / "worker.Dockerfile").read_text()


def test_the_optimizer_image_has_no_simulator_dependencies() -> None:
    image = read_image(DOCKER / "optimizer.Dockerfile")
    assert installed_packages(image, no_deps=False) == {"common", "services/optimizer"}
    # The `graspbo` command (root package) reads the worker's option definitions only.
    assert installed_packages(image, no_deps=True) == {"services/worker", "."}
    assert "assets" not in image.copies.values()
    command, _ = parse_command(image.entrypoint + image.cmd, "optimizer.Dockerfile")
    assert command == "router"
    image_paths_exist(image, image.entrypoint + image.cmd, "optimizer.Dockerfile", set())


def compose() -> dict:
    return yaml.safe_load((DOCKER / "compose.yaml").read_text())


def endpoint_port(endpoint: str) -> tuple[str, int]:
    host, _, port = endpoint.split("/", 1)[1].rpartition(":")
    return host, int(port)


def test_compose_runs_router_workers_and_optimizer_from_the_two_images() -> None:
    services = compose()["services"]
    assert set(services) == {"router", "worker", "optimizer"}
    dockerfiles = {}
    for svc in services.values():
        if "build" in svc:
            context = (DOCKER / svc["build"]["context"]).resolve()
            assert context == REPO, "images are built from the repository root"
            dockerfile = context / svc["build"]["dockerfile"]
            assert dockerfile.is_file(), dockerfile
            dockerfiles[svc["image"]] = dockerfile
    assert set(dockerfiles) == {svc["image"] for svc in services.values()}

    commands = {}
    for name, svc in services.items():
        image = read_image(dockerfiles[svc["image"]])
        argv = image.entrypoint + svc["command"]
        command, args = parse_command(argv, f"compose service {name}")
        volumes = {v.split(":")[1] for v in svc.get("volumes", [])}
        image_paths_exist(image, argv, f"compose service {name}", volumes)
        commands[name] = (command, args)
    assert {c for c, _ in commands.values()} == {"router", "worker", "optimizer"}

    router_args = next(a for c, a in commands.values() if c == "router")
    listen_ports = {endpoint_port(e)[1] for e in router_args.listen}
    published = {int(p.split(":")[1]) for p in services["router"].get("ports", [])}
    assert published <= listen_ports and published
    for name, (command, args) in commands.items():
        if command in ("worker", "optimizer"):
            for endpoint in args.connect:
                host, port = endpoint_port(endpoint)
                assert host in services and port in listen_ports, f"{name}: {endpoint}"
            assert "router" in services[name]["depends_on"]
        if command == "optimizer":
            out = str(args.out)
            assert any(out == v.split(":")[1] for v in services[name]["volumes"]), out


# ------------------------------------------------------------------------ guide
def guide_commands() -> list[list[str]]:
    """The guide's shell lines (```sh blocks), joined over backslash continuations."""
    text = GUIDE.read_text()
    lines: list[str] = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        lines += re.sub(r"\\\n\s*", " ", block).splitlines()
    out = []
    for raw in lines:
        line = raw.split(" #", 1)[0].strip()
        if not line or line.startswith("#"):
            continue
        for part in re.split(r"\s*(?:&&|;|\|)\s*", line):
            argv = shlex.split(part)
            while argv and (argv[0] in ("sudo", "exec") or "=" in argv[0]):
                argv = argv[1:]
            if argv[:3] == ["ip", "netns", "exec"]:
                argv = argv[4:]
            if argv:
                out.append(argv)
    return out


def is_graspbo(argv: list[str]) -> bool:
    name = PurePosixPath(argv[0]).name
    return name == "graspbo" or (name.startswith("python") and argv[1:3] == ["-m", WORKER_MODULE])


def test_the_guide_covers_the_topics_the_issue_asks_for() -> None:
    text = GUIDE.read_text().lower()
    for topic in ("adding workers", "ports", "lease", "timeout", "openssl", "tls", "access"):
        assert topic in text, topic


def test_every_graspbo_command_in_the_guide_parses() -> None:
    commands = [a for a in guide_commands() if is_graspbo(a)]
    seen = {parse_command(a, "deploy/README.md")[0] for a in commands}
    assert {"router", "worker", "optimizer"} <= seen


def test_every_repo_path_and_unit_the_guide_names_exists() -> None:
    text = GUIDE.read_text()
    named = re.findall(r"(?<![\w/])(?:deploy|assets|bench|common|services)/[\w./@-]*", text)
    for rel in {n.rstrip(".") for n in named}:
        assert (REPO / rel).exists(), f"deploy/README.md names {rel}, which does not exist"
    for unit in set(re.findall(r"graspbo-[\w-]+@?[^\s.`]*\.service", text)):
        template = re.sub(r"@.*\.service$", "@.service", unit)
        assert (SYSTEMD / template).is_file(), f"deploy/README.md names {unit}"


def test_the_guide_installs_every_host_path_the_units_use() -> None:
    install = " ".join(" ".join(a) for a in guide_commands())
    assert "venv /opt/graspbo" in install
    for prefix in HOST_COPIES:
        if prefix.startswith("/etc") or prefix.endswith("assets"):
            assert prefix.rstrip("/") in install, prefix


def test_the_guide_uses_the_make_secrets_script_that_ships() -> None:
    script = [a for a in guide_commands() if a[0].endswith("make-secrets.sh")]
    assert script, "the guide does not show how to make the certificates"
    for argv in script:
        assert (REPO / argv[0]).is_file()
    assert "openssl" in (DEPLOY / "secure" / "make-secrets.sh").read_text()
