"""The station's guard on every viser server it opens (trainee, instructor, designer, debrief):
nothing a browser sends is stored, applied or shown before it has been checked here
(docs/security.md).

viser applies whatever a client sends: a ``GuiUpdateMessage`` may set *any* attribute of a
widget's state (``{"update_cb": []}`` on the Stop button removed its callbacks for everyone;
``visible`` / ``disabled`` are broadcast to every screen), values are cast but never range-checked,
an upload is buffered to whatever size the client declares, and a client may ask the server to
open a public share tunnel. ``install(server, name)`` puts one check in front of viser's message
dispatch, at the level where a message has been decoded but no handler has seen it yet
(``WebsockServer._handle_incoming_message`` and, for per-client widgets,
``WebsockClientConnection._handle_incoming_message``). For every message, per client:

- only the message types viser's own browser client sends for the station's widgets pass; the
  share-tunnel requests and the form relay messages are always dropped;
- a token bucket over all messages (``Limits.msg_rate_hz`` / ``msg_burst``) and one over GUI
  input (updates, button holds, command palette: ``gui_rate_hz`` / ``gui_burst``); what exceeds
  them is dropped and counted (``rate_limited``); a client with more than ``flood_drops`` such
  drops within a second is disconnected (1008), so the rest of its flood is never read;
- a GUI update carries the ``value`` property only (anything else is dropped with the whole
  message), for a widget that exists, is visible and enabled, and the value must fit the widget:
  a slider or number field a real, finite, non-boolean number (out of its min..max it is
  **clipped** to the range; a browser slider rounds and may land a hair outside; NaN, infinities,
  strings, booleans are **dropped**), a checkbox a bool, a button ``True``, a dropdown or button
  group one of its options, a text at most ``Limits.text_chars`` characters, vectors and colours
  of their length and range; upload buttons, progress bars and unknown widget kinds take no
  update from a browser;
- uploads: only to an upload button, at most ``upload_rate_hz`` / ``upload_burst`` starts and
  ``max_open_uploads`` open transfers per client, declared size at most ``Limits.upload_bytes``
  (or the button's own cap, ``Guard.cap_upload``) *before anything is buffered*, and the parts
  must add up to no more than the declared size (otherwise the transfer is aborted and what was
  buffered is released);
- messages larger than ``Limits.message_bytes`` close the connection (1009) before they are read
  (viser's own limit is 50 MB);
- camera messages must be finite.

``Guard.protect(handle, what, token)`` makes a button an action that needs a token on that
server (on a non-loopback host, the trainee's Stop: docs/security.md): a click from a client that
has not entered the token is dropped and the client told so; each screen gets a "Station access"
field for the token (wrong tokens slowed to one try a second).

Drops are logged at most once a second per server; ``Guard.counts`` (by reason) and
``Guard.take_rate_limited()`` (new rate-limit drops since the last call, in all and by client)
let the station record them as an event, in a classroom on the seat of the client that sent
them. The guard relies on viser internals; ``check_viser()``
verifies all of them and ``install`` raises ``GuardUnavailable`` with the missing names at
start-up rather than running unguarded (tests/test_guard_ws.py pins it).
"""
from __future__ import annotations

import asyncio
import logging
import math
import secrets
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger("station.guard")

TOKEN_DELAY_S = 1.0


class GuardUnavailable(RuntimeError):
    """The installed viser lacks an internal the guard relies on: the station refuses to start."""


@dataclass(frozen=True)
class Limits:
    msg_rate_hz: float = 1000.0       # every message from one client (camera moves included)
    msg_burst: float = 2000.0
    gui_rate_hz: float = 200.0        # GUI input from one client (slider drags send ~60/s)
    gui_burst: float = 400.0
    upload_rate_hz: float = 1.0       # upload starts per client
    upload_burst: float = 4.0
    max_open_uploads: int = 2         # transfers open at once per client
    upload_bytes: int = 2 * 1024 * 1024          # declared size of one upload (per-button caps below)
    upload_stale_s: float = 60.0      # an open transfer without a part for this long is dropped
    message_bytes: int = 1024 * 1024 + 64 * 1024  # one websocket message (upload parts are 512 KiB)
    text_chars: int = 10_000
    number_abs_max: float = 1e15      # a number field without bounds
    filename_chars: int = 255
    flood_drops: int = 2000           # rate-limit drops within one second that close the client (1008)


# The client->server messages of viser's browser client (client/src), by type name.
GUI_INPUT = ("GuiUpdateMessage", "GuiButtonHoldMessage", "CommandTriggerMessage")
ALLOWED = frozenset(GUI_INPUT + (
    "ViewerCameraMessage", "FileTransferStartUpload", "FileTransferPart", "ScenePointerMessage",
    "SceneNodeClickMessage", "SceneNodeDragMessage", "TransformControlsUpdateMessage",
    "TransformControlsDragStartMessage", "TransformControlsDragEndMessage", "GetRenderResponseMessage",
    "LocalStorageGetItemResponseMessage", "GuiFormSubmitMessage"))
# never: a client must not open a public tunnel to the station, nor relay messages to other screens
REFUSED = frozenset(("ShareUrlRequest", "ShareUrlDisconnect", "GuiFormDirtyMessage"))

_HANDLE_CLASSES = ("GuiButtonHandle", "GuiUploadButtonHandle", "GuiCheckboxHandle", "GuiTextHandle",
                   "GuiNumberHandle", "GuiSliderHandle", "GuiMultiSliderHandle", "GuiRgbHandle", "GuiRgbaHandle",
                   "GuiVector2Handle", "GuiVector3Handle", "GuiButtonGroupHandle", "GuiDropdownHandle",
                   "GuiProgressBarHandle")
_MESSAGES = {"GuiUpdateMessage": ("uuid", "updates"),
             "FileTransferStartUpload": ("source_component_uuid", "transfer_uuid", "filename", "part_count",
                                         "size_bytes"),
             "FileTransferPart": ("transfer_uuid", "part_index", "content"),
             "ViewerCameraMessage": ("wxyz", "position", "fov", "near", "far", "look_at", "up_direction")}


def check_viser() -> None:
    """Raise ``GuardUnavailable`` naming every viser / websockets internal the guard needs and
    the installed versions lack."""
    missing = []
    try:
        import dataclasses

        import viser
        from viser import _gui_handles as H
        from viser import _messages as M
        from viser import infra
    except Exception as exc:   # pragma: no cover - viser is a dependency
        raise GuardUnavailable(f"viser cannot be imported: {exc}") from exc
    for cls, attrs in ((infra.WebsockServer, ("_handle_incoming_message", "_client_connect_cb",
                                              "_client_disconnect_cb", "_live_connections")),
                       (infra.WebsockClientConnection, ("_handle_incoming_message",)),
                       (viser.ViserServer, ("get_clients", "_websock_server", "_connected_clients")),
                       (viser.ClientHandle, ("gui", "add_notification")),
                       (viser.GuiApi, ("_gui_input_handle_from_uuid", "_current_file_upload_states"))):
        missing += [f"{cls.__name__}.{a}" for a in attrs if not hasattr(cls, a) and a not in
                    _instance_attrs(cls)]
    missing += [f"viser._gui_handles.{n}" for n in _HANDLE_CLASSES if not hasattr(H, n)]
    for name, fields in _MESSAGES.items():
        cls = getattr(M, name, None)
        if cls is None:
            missing.append(f"viser._messages.{name}")
            continue
        have = {f.name for f in dataclasses.fields(cls)}
        missing += [f"{name}.{f}" for f in fields if f not in have]
    for n in ALLOWED | REFUSED:
        if not hasattr(M, n):
            missing.append(f"viser._messages.{n}")
    try:
        from websockets.server import ServerProtocol
        if not hasattr(ServerProtocol(), "max_message_size"):
            missing.append("websockets Protocol.max_message_size")
    except Exception as exc:
        missing.append(f"websockets.server.ServerProtocol ({exc})")
    if missing:
        raise GuardUnavailable(
            f"the station's input guard (station/guard.py) does not support the installed viser "
            f"{getattr(viser, '__version__', '?')}: missing {', '.join(missing)}. Refusing to serve unguarded "
            f"pages; install the viser version in pyproject.toml or update station/guard.py.")


def _instance_attrs(cls) -> set[str]:
    """Attributes set in ``__init__`` (looked up in its source: the class has no instance yet)."""
    import inspect
    try:
        src = inspect.getsource(cls.__init__)
    except (OSError, TypeError):
        return set()
    import re
    return set(re.findall(r"self\.(\w+)\s*[:=]", src))


class TokenBucket:
    def __init__(self, rate: float, burst: float):
        self.rate, self.burst = float(rate), float(burst)
        self.tokens = float(burst)
        self.t = time.monotonic()

    def take(self, n: float = 1.0) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.t) * self.rate)
        self.t = now
        if self.tokens >= n:
            self.tokens -= n
            return True
        return False


@dataclass
class _Transfer:
    declared: int
    part_count: int
    received: int = 0
    parts: set = field(default_factory=set)
    last: float = field(default_factory=time.monotonic)


@dataclass
class _Client:
    msgs: TokenBucket
    gui: TokenBucket
    uploads: TokenBucket
    transfers: dict = field(default_factory=dict)
    dropped: Counter = field(default_factory=Counter)
    unlocked: bool = False
    told: float = -1e9
    window: float = 0.0               # start of the current one-second window of rate-limit drops
    window_drops: int = 0
    kicked: bool = False


class _Drop(Exception):
    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def _real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _clip(v: float, lo, hi) -> float:
    if lo is not None and v < lo:
        return type(v)(lo) if isinstance(v, int) and float(lo).is_integer() else lo
    if hi is not None and v > hi:
        return type(v)(hi) if isinstance(v, int) and float(hi).is_integer() else hi
    return v


class Guard:
    """One server's guard (see the module docstring); made by ``install``."""

    def __init__(self, server, name: str, limits: Limits | None = None):
        from viser import _gui_handles as H
        self.H = H
        self.server = server
        self.name = name
        self.limits = limits or Limits()
        self.counts: Counter = Counter()        # drops by reason, since start
        self.clipped = 0                        # values clipped into their widget's range
        self.rate_limited = 0                   # drops for a rate limit, since start
        self._rate_taken = 0
        self._clients: dict[int, _Client] = {}
        self._lock = threading.Lock()
        self._log_next = 0.0
        self._report_pending = False
        self._logged: Counter = Counter()
        self._upload_caps: dict[str, int] = {}
        self._protected: dict[str, str] = {}    # widget uuid -> what it does ("Stop")
        self._protected_labels: dict[str, str] = {}   # button label -> what it does
        self.token: str | None = None
        self.refused_tokens = 0
        # called (viser's event-loop thread, at most once a second) with the rate-limit drops
        # since the last call and the same drops by client ({client id: count}): the station
        # records them as an event, in a classroom on the sim thread of the client's seat
        self.on_rate_limited = None
        self._rate_by_client: Counter = Counter()   # rate-limit drops by client, since the last report

    # --- set-up ------------------------------------------------------------------------------
    def _wrap(self) -> None:
        ws = self.server._websock_server
        inner = ws._handle_incoming_message

        async def guarded(client_id, message):
            if self.admit(client_id, message):
                await inner(client_id, message)
        ws._handle_incoming_message = guarded

        def on_connect(conn) -> None:   # infra level: before viser's own callbacks and any message
            self._client(conn.client_id)
            inner_c = conn._handle_incoming_message

            async def guarded_c(client_id, message):
                if self.admit(client_id, message):
                    await inner_c(client_id, message)
            conn._handle_incoming_message = guarded_c
            raw = ws._live_connections.get(conn.client_id)
            proto = getattr(raw, "protocol", None)
            if proto is not None:
                proto.max_message_size = self.limits.message_bytes

        def on_disconnect(conn) -> None:
            with self._lock:
                self._clients.pop(conn.client_id, None)
        ws._client_connect_cb.insert(0, on_connect)
        ws._client_disconnect_cb.append(on_disconnect)
        # a client that connected between the server's start and now (the station is still
        # being built: no widget exists yet) is closed; it reconnects through the guard
        if ws._live_connections:
            ws.disconnect_all_clients()

    def _client(self, client_id: int) -> _Client:
        c = self._clients.get(client_id)
        if c is None:
            lim = self.limits
            with self._lock:
                c = self._clients.setdefault(client_id, _Client(
                    TokenBucket(lim.msg_rate_hz, lim.msg_burst), TokenBucket(lim.gui_rate_hz, lim.gui_burst),
                    TokenBucket(lim.upload_rate_hz, lim.upload_burst)))
        return c

    def cap_upload(self, handle, max_bytes: int) -> None:
        """This upload button's own cap on the declared size (below or above ``Limits.upload_bytes``)."""
        self._upload_caps[handle._impl.uuid] = int(max_bytes)

    def protect(self, target, what: str, token: str | None = None) -> str:
        """``target`` works only for clients that entered ``token`` (made if None) on this server;
        returns the token. ``target``: a button handle, or a label (every button of this server
        with that label, per-client panels' included: a classroom's). Adds the "Station access"
        field to every screen."""
        first = self.token is None
        self.token = self.token or token or secrets.token_urlsafe(9)
        if isinstance(target, str):
            self._protected_labels[target] = what
        else:
            self._protected[target._impl.uuid] = what
        if first:
            self.server.on_client_connect(self._access_field)
        return self.token

    def _access_field(self, client) -> None:
        try:
            with client.gui.add_folder("Station access", expand_by_default=False):
                client.gui.add_markdown(f"{self._what()}: ask your instructor, "
                                        "or enter the trainee token printed by the station.")
                text = client.gui.add_text("Trainee token", "")
                ok = client.gui.add_button("Enter")
        except Exception:
            log.error("guard[%s]: access field not built", self.name, exc_info=True)
            return
        last = [0.0]

        def check(_event):
            now = time.monotonic()
            if now - last[0] < TOKEN_DELAY_S:
                client.add_notification(title="Wait", body="Wait a second after a wrong token.",
                                        auto_close_seconds=3.0, color="yellow")
                return
            if secrets.compare_digest(str(text.value).strip(), self.token or ""):
                self._client(client.client_id).unlocked = True
                text.value = ""
                client.add_notification(title="Unlocked", body=f"This screen may now use {self._what()}.",
                                        auto_close_seconds=4.0, color="green")
            else:
                last[0] = now
                self.refused_tokens += 1
                log.warning("guard[%s]: wrong trainee token (client %s, %d so far)", self.name,
                            client.client_id, self.refused_tokens)
                text.value = ""
                client.add_notification(title="Refused", body="Wrong token.", auto_close_seconds=5.0, color="red")
        ok.on_click(check)

    def _what(self) -> str:
        return ", ".join(sorted(set(self._protected.values()) | set(self._protected_labels.values())))

    def unlock(self, client_id: int) -> None:
        self._client(client_id).unlocked = True

    # --- counts ------------------------------------------------------------------------------
    def take_rate_limited(self) -> tuple[int, dict[int, int]]:
        """Rate-limit drops since the last call: (how many, {client id: how many}); also what
        ``on_rate_limited`` is given."""
        with self._lock:
            n = self.rate_limited - self._rate_taken
            self._rate_taken = self.rate_limited
            by_client, self._rate_by_client = dict(self._rate_by_client), Counter()
        return n, by_client

    def _drop(self, client_id: int, reason: str) -> bool:
        with self._lock:
            self.counts[reason] += 1
            if reason.startswith("rate"):
                self.rate_limited += 1
                self._rate_by_client[client_id] += 1
            c = self._clients.get(client_id)
            now = time.monotonic()
            if c is not None:
                c.dropped[reason] += 1
                if reason.startswith("rate"):
                    if now - c.window >= 1.0:
                        c.window, c.window_drops = now, 0
                    c.window_drops += 1
                    if c.window_drops > self.limits.flood_drops and not c.kicked:
                        c.kicked = True
                        self._kick(client_id)
            if now < self._log_next:
                if not self._report_pending:   # report the rest when the second is over
                    self._report_pending = True
                    try:
                        asyncio.get_running_loop().call_later(self._log_next - now, self._report, client_id)
                    except RuntimeError:      # not on an event loop (a direct call): next drop reports
                        self._report_pending = False
                return False
        self._report(client_id)
        return False

    def _kick(self, client_id: int) -> None:
        """Close a client flooding far beyond its limits (what it sent and the server has not read
        yet is never read); a real browser reconnects."""
        self.counts["flood_disconnect"] += 1
        log.warning("guard[%s]: client %s flooding (> %d drops in a second): disconnected", self.name, client_id,
                    self.limits.flood_drops)
        conn = self.server._websock_server._live_connections.get(client_id)
        if conn is not None:
            try:
                asyncio.get_running_loop().create_task(conn.close(1008, "message flood"))
            except RuntimeError:
                pass

    def _report(self, client_id) -> None:
        """Log the drops since the last report (at most once a second) and hand the rate-limit
        drops to ``on_rate_limited``."""
        with self._lock:
            self._report_pending = False
            self._log_next = time.monotonic() + 1.0
            new = self.counts - self._logged
            self._logged = Counter(self.counts)
        if new:
            log.warning("guard[%s]: dropped from browsers since the last report: %s (client %s the latest)",
                        self.name, ", ".join(f"{k} {v}" for k, v in sorted(new.items())), client_id)
        n, by_client = self.take_rate_limited()
        if n and self.on_rate_limited is not None:
            try:
                self.on_rate_limited(n, by_client)
            except Exception:
                log.error("guard[%s]: on_rate_limited failed", self.name, exc_info=True)

    # --- the check ---------------------------------------------------------------------------
    def admit(self, client_id: int, message) -> bool:
        """The one decision per message (viser dispatches each message twice, to the server's
        and to the client's handlers: the verdict is kept on the message)."""
        verdict = getattr(message, "_station_guard", None)
        if verdict is not None:
            return verdict
        try:
            verdict = self._check(client_id, message)
        except _Drop as d:
            verdict = self._drop(client_id, d.reason)
        except Exception:   # a malformed message never reaches viser's handlers
            log.debug("guard[%s]: bad message", self.name, exc_info=True)
            verdict = self._drop(client_id, "malformed")
        try:
            message._station_guard = verdict
        except Exception:
            pass
        return verdict

    def _check(self, client_id: int, message) -> bool:
        kind = type(message).__name__
        if kind in REFUSED or kind not in ALLOWED:
            raise _Drop(f"type:{kind}")
        c = self._clients.get(client_id)
        if c is None:   # not (or no longer) connected through the guard
            raise _Drop("unknown_client")
        if not c.msgs.take():
            raise _Drop("rate:messages")
        if kind in GUI_INPUT and not c.gui.take():
            raise _Drop("rate:gui")
        if kind == "GuiUpdateMessage":
            self._check_update(client_id, c, message)
        elif kind in ("GuiButtonHoldMessage", "CommandTriggerMessage"):
            if kind == "GuiButtonHoldMessage":
                h = self._handle(client_id, message.uuid)
                if h is not None:
                    self._check_usable(client_id, c, h)
        elif kind == "FileTransferStartUpload":
            self._check_upload_start(client_id, c, message)
        elif kind == "FileTransferPart":
            self._check_upload_part(client_id, c, message)
        elif kind == "ViewerCameraMessage":
            for f in ("wxyz", "position", "look_at", "up_direction"):
                if not all(_real(v) for v in getattr(message, f)):
                    raise _Drop("camera")
            if not all(_real(getattr(message, f)) for f in ("fov", "near", "far")):
                raise _Drop("camera")
        return True

    def _handle(self, client_id: int, uuid: Any):
        if not isinstance(uuid, str):
            raise _Drop("malformed")
        h = self.server.gui._gui_input_handle_from_uuid.get(uuid)
        if h is None:
            client = self.server._connected_clients.get(client_id)
            if client is not None:
                h = client.gui._gui_input_handle_from_uuid.get(uuid)
        return h

    def _check_usable(self, client_id: int, c: _Client, h) -> None:
        props = getattr(h._impl, "props", None)
        if props is not None and (getattr(props, "disabled", False) or not getattr(props, "visible", True)):
            raise _Drop("disabled")
        what = self._protected.get(h._impl.uuid)
        if what is None and self._protected_labels and isinstance(h, self.H.GuiButtonHandle):
            what = self._protected_labels.get(getattr(props, "label", None))
        if what is not None and not c.unlocked:
            client = self.server._connected_clients.get(client_id)
            now = time.monotonic()
            if client is not None and now - c.told >= 2.0:   # told once, not once per click of a flood
                c.told = now
                try:
                    client.add_notification(title=f"{what}: not from this screen",
                                            body=f"{what} needs the instructor (or the trainee token: "
                                                 "'Station access' below).", auto_close_seconds=6.0, color="yellow")
                except Exception:
                    pass
            raise _Drop("needs_token")

    def _check_update(self, client_id: int, c: _Client, message) -> None:
        updates = message.updates
        if not isinstance(updates, dict) or set(updates) != {"value"}:
            raise _Drop("property")
        h = self._handle(client_id, message.uuid)
        if h is None:
            raise _Drop("unknown_widget")
        self._check_usable(client_id, c, h)
        value = self._value(h, updates["value"])
        if value is not updates["value"]:
            message.updates = {"value": value}

    def _value(self, h, v):
        """``v`` as the widget ``h`` may take it (clipped into its range), or ``_Drop``."""
        H, lim = self.H, self.limits
        p = h._impl.props
        if isinstance(h, H.GuiButtonHandle):
            if v is not True:
                raise _Drop("value")
            return v
        if isinstance(h, H.GuiCheckboxHandle):
            if not isinstance(v, bool):
                raise _Drop("value")
            return v
        if isinstance(h, H.GuiTextHandle):
            if not isinstance(v, str) or len(v) > lim.text_chars:
                raise _Drop("value")
            return v
        if isinstance(h, (H.GuiDropdownHandle, H.GuiButtonGroupHandle)):
            if not isinstance(v, str) or v not in tuple(p.options):
                raise _Drop("value")
            return v
        if isinstance(h, (H.GuiSliderHandle, H.GuiNumberHandle)):
            if not _real(v):
                raise _Drop("value")
            lo, hi = getattr(p, "min", None), getattr(p, "max", None)
            if lo is None and hi is None and abs(v) > lim.number_abs_max:
                raise _Drop("value")
            out = _clip(v, lo, hi)
            if out != v:
                self.clipped += 1
            return out
        if isinstance(h, (H.GuiRgbHandle, H.GuiRgbaHandle)):
            n = 3 if isinstance(h, H.GuiRgbHandle) else 4
            if not isinstance(v, (list, tuple)) or len(v) != n or not all(
                    _real(x) and float(x).is_integer() and 0 <= x <= 255 for x in v):
                raise _Drop("value")
            return v
        if isinstance(h, (H.GuiVector2Handle, H.GuiVector3Handle, H.GuiMultiSliderHandle)):
            cur = h._impl.value
            if not isinstance(v, (list, tuple)) or len(v) != len(cur) or not all(_real(x) for x in v):
                raise _Drop("value")
            lo, hi = getattr(p, "min", None), getattr(p, "max", None)
            out = []
            for i, x in enumerate(v):
                a = lo[i] if isinstance(lo, (tuple, list)) else lo
                b = hi[i] if isinstance(hi, (tuple, list)) else hi
                if a is None and b is None and abs(x) > lim.number_abs_max:
                    raise _Drop("value")
                out.append(_clip(x, a, b))
            if isinstance(h, H.GuiMultiSliderHandle):
                out.sort()
            if list(out) != list(v):
                self.clipped += 1
                return out
            return v
        # upload buttons (value set by the upload), progress bars, anything unknown
        raise _Drop("widget_kind")

    def _check_upload_start(self, client_id: int, c: _Client, m) -> None:
        lim = self.limits
        h = self._handle(client_id, m.source_component_uuid)
        if h is None or not isinstance(h, self.H.GuiUploadButtonHandle):
            raise _Drop("upload:target")
        self._check_usable(client_id, c, h)
        now = time.monotonic()
        for tid, t in list(c.transfers.items()):   # forget stale ones (their client went quiet)
            if now - t.last > lim.upload_stale_s:
                self._abort(client_id, c, tid)
        cap = self._upload_caps.get(h._impl.uuid, lim.upload_bytes)
        size, parts = m.size_bytes, m.part_count
        if not (isinstance(size, int) and isinstance(parts, int)) or size < 0 or parts < 0:
            raise _Drop("upload:malformed")
        if size > cap:
            self._tell(client_id, "Upload refused", f"{m.filename!s:.60} is {size / 1048576:.1f} MiB; "
                                                    f"the limit here is {cap / 1048576:.1f} MiB.")
            raise _Drop("upload:too_large")
        if (size == 0) != (parts == 0) or parts > size or (size > 0 and parts > 1 + size // 1024):
            raise _Drop("upload:malformed")
        if not isinstance(m.filename, str) or len(m.filename) > lim.filename_chars:
            raise _Drop("upload:malformed")
        if m.transfer_uuid in c.transfers or len(c.transfers) >= lim.max_open_uploads:
            raise _Drop("upload:open")
        if not c.uploads.take():
            raise _Drop("rate:uploads")
        if parts:
            c.transfers[m.transfer_uuid] = _Transfer(size, parts)

    def _check_upload_part(self, client_id: int, c: _Client, m) -> None:
        t = c.transfers.get(m.transfer_uuid)
        if t is None:   # not a transfer this client opened through the guard
            raise _Drop("upload:unknown")
        content = m.content
        if not isinstance(content, (bytes, bytearray, memoryview)) or not isinstance(m.part_index, int) \
                or not 0 <= m.part_index < t.part_count or m.part_index in t.parts \
                or t.received + len(content) > t.declared:
            self._abort(client_id, c, m.transfer_uuid)
            raise _Drop("upload:parts")
        t.received += len(content)
        t.parts.add(m.part_index)
        t.last = time.monotonic()
        if len(t.parts) == t.part_count:
            c.transfers.pop(m.transfer_uuid, None)

    def _abort(self, client_id: int, c: _Client, transfer_uuid: str) -> None:
        """Forget a transfer, here and in viser (what it buffered is released)."""
        c.transfers.pop(transfer_uuid, None)
        apis = [self.server.gui]
        client = self.server._connected_clients.get(client_id)
        if client is not None:
            apis.append(client.gui)
        for api in apis:
            getattr(api, "_current_file_upload_states", {}).pop(transfer_uuid, None)

    def _tell(self, client_id: int, title: str, body: str) -> None:
        client = self.server._connected_clients.get(client_id)
        if client is not None:
            try:
                client.add_notification(title=title, body=body, auto_close_seconds=8.0, color="red")
            except Exception:
                pass


def install(server, name: str, limits: Limits | None = None) -> Guard:
    """Guard ``server`` (a ``viser.ViserServer``); raises ``GuardUnavailable`` if the installed
    viser lacks what the guard needs. Idempotent: a second call returns the first guard."""
    existing = getattr(server, "_station_guard", None)
    if existing is not None:
        return existing
    check_viser()
    g = Guard(server, name, limits)
    g._wrap()
    server._station_guard = g
    return g


def guard_of(server) -> Guard | None:
    return getattr(server, "_station_guard", None)
