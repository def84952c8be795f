//! A minimal Chrome DevTools Protocol client over tungstenite: launch Debian's Chromium
//! headless (the machine's flags, a fresh profile), open a page, evaluate JavaScript, send key
//! events, take screenshots. Every wait is bounded.

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use serde_json::{Value, json};
use tungstenite::{Message, WebSocket};

pub const CHROMIUM: &str = "/usr/bin/chromium";

pub struct Browser {
    child: Child,
    ws: WebSocket<TcpStream>,
    next_id: u64,
    session: String,
    _profile: tempfile::TempDir,
}

impl Browser {
    /// Starts Chromium and opens `url` in a new page. Fails (never skips) without Chromium.
    pub fn launch(url: &str) -> Result<Self> {
        if !Path::new(CHROMIUM).exists() {
            bail!(
                "{CHROMIUM} is missing: the browser tests need Debian's chromium \
                 (.ci/chromium-up runs `apt-get install -y chromium`)"
            );
        }
        let profile = tempfile::tempdir()?;
        let mut child = Command::new(CHROMIUM)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                // WebGL on the CPU (SwiftShader) without a GPU.
                "--enable-unsafe-swiftshader",
                "--use-angle=swiftshader",
                "--window-size=960,600",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {CHROMIUM}"))?;
        // "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/ID" on stderr.
        let stderr = child.stderr.take().context("chromium stderr")?;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(|l| l.ok()) {
                if let Some(i) = line.find("ws://") {
                    let _ = tx.send(line[i..].trim().to_string());
                }
            }
        });
        let ws_url = match rx.recv_timeout(Duration::from_secs(30)) {
            Ok(u) => u,
            Err(_) => {
                let _ = child.kill();
                let _ = child.wait();
                bail!("chromium printed no DevTools address within 30 s");
            }
        };
        let hostport = ws_url
            .trim_start_matches("ws://")
            .split('/')
            .next()
            .context("devtools address")?
            .to_string();
        let stream = TcpStream::connect(&hostport)?;
        stream.set_read_timeout(Some(Duration::from_secs(2)))?;
        stream.set_write_timeout(Some(Duration::from_secs(10)))?;
        let (ws, _) = tungstenite::client(ws_url.as_str(), stream)
            .map_err(|e| anyhow!("devtools websocket: {e}"))?;
        let mut b = Browser {
            child,
            ws,
            next_id: 0,
            session: String::new(),
            _profile: profile,
        };
        let target = b.call_browser("Target.createTarget", json!({ "url": url }))?;
        let target_id = target["targetId"].as_str().context("targetId")?.to_string();
        let att = b.call_browser(
            "Target.attachToTarget",
            json!({ "targetId": target_id, "flatten": true }),
        )?;
        b.session = att["sessionId"].as_str().context("sessionId")?.to_string();
        b.call("Page.enable", json!({}))?;
        b.call("Runtime.enable", json!({}))?;
        Ok(b)
    }

    fn send(
        &mut self,
        method: &str,
        params: Value,
        session: Option<String>,
        timeout: Duration,
    ) -> Result<Value> {
        self.next_id += 1;
        let id = self.next_id;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = session {
            msg["sessionId"] = Value::String(s);
        }
        self.ws.send(Message::Text(msg.to_string().into()))?;
        let deadline = Instant::now() + timeout;
        loop {
            if Instant::now() > deadline {
                bail!("{method}: no answer within {timeout:?}");
            }
            match self.ws.read() {
                Ok(Message::Text(t)) => {
                    let v: Value = serde_json::from_str(&t)?;
                    if v["id"].as_u64() == Some(id) {
                        if let Some(e) = v.get("error") {
                            bail!("{method}: {e}");
                        }
                        return Ok(v["result"].clone());
                    }
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(e) => bail!("{method}: {e}"),
            }
        }
    }

    fn call_browser(&mut self, method: &str, params: Value) -> Result<Value> {
        self.send(method, params, None, Duration::from_secs(30))
    }

    /// A command to the page.
    pub fn call(&mut self, method: &str, params: Value) -> Result<Value> {
        let s = self.session.clone();
        self.send(method, params, Some(s), Duration::from_secs(60))
    }

    /// Evaluates `expr` in the page (awaiting a promise), returning its value.
    pub fn eval(&mut self, expr: &str) -> Result<Value> {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expr, "awaitPromise": true, "returnByValue": true }),
        )?;
        if let Some(e) = r.get("exceptionDetails") {
            bail!("`{expr}` threw: {e}");
        }
        Ok(r["result"]["value"].clone())
    }

    /// Polls `expr` until it is `true` (at most `timeout`).
    /// Evaluation errors (a page being reloaded has no context) count as "not yet".
    pub fn wait_for(&mut self, expr: &str, timeout: Duration) -> Result<()> {
        let deadline = Instant::now() + timeout;
        let mut last = String::new();
        while Instant::now() < deadline {
            match self.eval(expr) {
                Ok(Value::Bool(true)) => return Ok(()),
                Ok(v) => last = v.to_string(),
                Err(e) => last = e.to_string(),
            }
            std::thread::sleep(Duration::from_millis(25));
        }
        bail!("`{expr}` not true within {timeout:?} (last: {last})")
    }

    /// A key press (down and up) of a lower-case letter or a digit at wall-clock time `at_epoch_ms`:
    /// waits until then and time-stamps the events with it, as an operating system
    /// time-stamps a keyboard's events (the renderer's delay in handling them does not move
    /// `event.timeStamp`).
    pub fn key_at(&mut self, k: char, at_epoch_ms: f64) -> Result<()> {
        let now_ms = || -> Result<f64> {
            Ok(std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)?
                .as_secs_f64()
                * 1000.0)
        };
        let wait = (at_epoch_ms - now_ms()?).clamp(0.0, 60_000.0);
        std::thread::sleep(Duration::from_secs_f64(wait / 1000.0));
        self.key_stamped(k, at_epoch_ms / 1000.0)
    }

    /// A key press (down and up) of a lower-case letter, time-stamped now.
    pub fn key(&mut self, k: char) -> Result<()> {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)?
            .as_secs_f64();
        self.key_stamped(k, now)
    }

    fn key_stamped(&mut self, k: char, now: f64) -> Result<()> {
        let code = if k.is_ascii_digit() {
            format!("Digit{k}")
        } else {
            format!("Key{}", k.to_ascii_uppercase())
        };
        let vk = k.to_ascii_uppercase() as u32;
        for ty in ["keyDown", "keyUp"] {
            self.call(
                "Input.dispatchKeyEvent",
                json!({ "type": ty, "key": k.to_string(), "code": code, "text": if ty == "keyDown" { k.to_string() } else { String::new() }, "windowsVirtualKeyCode": vk, "timestamp": now }),
            )?;
        }
        Ok(())
    }

    /// A left click at page coordinates.
    pub fn click(&mut self, x: f64, y: f64) -> Result<()> {
        for ty in ["mousePressed", "mouseReleased"] {
            self.call(
                "Input.dispatchMouseEvent",
                json!({ "type": ty, "x": x, "y": y, "button": "left", "clickCount": 1 }),
            )?;
        }
        Ok(())
    }

    /// A left click (press and release) at page coordinates at wall-clock time `at_epoch_ms`:
    /// waits until then and time-stamps the events with it, as [`Browser::key_at`] does.
    pub fn click_at(&mut self, x: f64, y: f64, at_epoch_ms: f64) -> Result<()> {
        let now_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)?
            .as_secs_f64()
            * 1000.0;
        let wait = (at_epoch_ms - now_ms).clamp(0.0, 60_000.0);
        std::thread::sleep(Duration::from_secs_f64(wait / 1000.0));
        for ty in ["mousePressed", "mouseReleased"] {
            self.call(
                "Input.dispatchMouseEvent",
                json!({ "type": ty, "x": x, "y": y, "button": "left", "clickCount": 1, "timestamp": at_epoch_ms / 1000.0 }),
            )?;
        }
        Ok(())
    }

    /// A PNG screenshot of the viewport.
    pub fn screenshot(&mut self) -> Result<Vec<u8>> {
        use base64::Engine;
        let r = self.call("Page.captureScreenshot", json!({ "format": "png" }))?;
        let data = r["data"].as_str().context("screenshot data")?;
        Ok(base64::engine::general_purpose::STANDARD.decode(data)?)
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Decodes a PNG into (width, height, RGBA bytes).
pub fn decode_png(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>)> {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(
        png::Transformations::normalize_to_color8() | png::Transformations::ALPHA,
    );
    let mut reader = dec.read_info()?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf)?;
    buf.truncate(info.buffer_size());
    let ch = info.color_type.samples();
    let rgba: Vec<u8> = if ch == 4 {
        buf
    } else {
        buf.chunks(ch)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect()
    };
    Ok((info.width, info.height, rgba))
}
