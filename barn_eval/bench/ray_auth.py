"""Ray's token authentication, for the Ray executor.

Ray releases with token authentication (``ray._raylet.AuthenticationTokenLoader``; Ray 2.61 turns it
on by default) read three environment variables: ``RAY_AUTH_MODE`` (``token`` or ``disabled``),
``RAY_AUTH_TOKEN`` (the token itself) and ``RAY_AUTH_TOKEN_PATH`` (a file holding it), in that
order before ``~/.ray/auth_token``.

- The private cluster of ``--executor ray`` gets a token of its own: a random one, written to a
  0600 file in the cluster's private folder (0700; Ray's own temp folder, which Ray opens to all,
  is a sub-folder of it), given to ``ray start`` and to this process's ``ray.init`` through
  ``RAY_AUTH_MODE=token`` and ``RAY_AUTH_TOKEN_PATH``, and removed with the folder when the cluster
  ends. Authentication stays on; no token is written anywhere else.
- ``--ray-address`` joins a cluster with the user's own token, from the user's environment; a
  connection refused for want of a token names the variables to set.

Older Ray (no token authentication) is detected by :func:`supported` and left as it was.
"""

from __future__ import annotations

import os
import secrets
from contextlib import contextmanager
from pathlib import Path

MODE_VAR = "RAY_AUTH_MODE"
TOKEN_VAR = "RAY_AUTH_TOKEN"
PATH_VAR = "RAY_AUTH_TOKEN_PATH"
TOKEN_FILE = "auth_token"


def supported() -> bool:
    """True when the installed Ray has token authentication."""
    try:
        from ray._raylet import AuthenticationTokenLoader  # noqa: F401
    except ImportError:
        return False
    return True


def new_token_file(folder: Path) -> Path:
    """A fresh random token in ``folder/auth_token``, readable by this user only."""
    path = Path(folder) / TOKEN_FILE
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(32))
    return path


def cluster_env(env: dict, token_file: Path | None) -> dict:
    """``env`` for the processes of a cluster whose token is in ``token_file`` (None: unchanged)."""
    if token_file is None:
        return env
    env = {k: v for k, v in env.items() if k != TOKEN_VAR}  # RAY_AUTH_TOKEN would win over the file
    env.update({MODE_VAR: "token", PATH_VAR: str(token_file)})
    return env


def reset_token_cache() -> None:
    """Forget the token Ray loaded in this process, so the next ``ray.init`` reads the environment again."""
    try:
        from ray._raylet import AuthenticationTokenLoader, Config
    except ImportError:
        return
    Config.initialize("")  # RAY_AUTH_MODE is read into Ray's config: read it again
    loader = AuthenticationTokenLoader.instance()
    if hasattr(loader, "reset_cache"):
        loader.reset_cache()


@contextmanager
def driver_env(token_file: Path | None):
    """This process's environment set to the token in ``token_file`` for the block (None: unchanged)."""
    if token_file is None:
        yield
        return
    saved = {v: os.environ.get(v) for v in (MODE_VAR, TOKEN_VAR, PATH_VAR)}
    os.environ.update(cluster_env({}, token_file))
    os.environ.pop(TOKEN_VAR, None)
    reset_token_cache()
    try:
        yield
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value
        reset_token_cache()


def is_auth_error(exc: BaseException) -> bool:
    """True when ``exc`` (or what caused it) is Ray refusing a missing or wrong token."""
    while exc is not None:
        if type(exc).__name__ == "AuthenticationError" or "token authentication" in str(exc).lower():
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def connect_error(address: str, exc: BaseException) -> str:
    """The one-line message of a failed connection to the cluster at ``address``."""
    if is_auth_error(exc):
        return (f"the Ray cluster at {address} did not accept this runner: it has token authentication on and "
                f"no valid token was given; set {TOKEN_VAR} to the cluster's token (`ray get-auth-token` on its "
                f"head node) or {PATH_VAR} to a file holding it (or {MODE_VAR}=disabled if the cluster runs "
                f"without authentication), then rerun")
    detail = " ".join(str(exc).split())[:200]
    return (f"could not connect to the Ray cluster at {address} ({type(exc).__name__}: {detail}); check "
            f"--ray-address / RAY_ADDRESS, or leave both unset for a private cluster")
