//! HTTPS served directly (`online.tls`): a throwaway self-signed certificate (rcgen) for
//! localhost / 127.0.0.1; a rustls client (ring) gets the API over TLS, plain HTTP to the TLS
//! port gets no answer, a key or certificate that cannot be used is `Error::Tls` naming its file,
//! and a client that connects and says nothing holds up no one.

mod common;

use std::future::poll_fn;
use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::pin::Pin;
use std::sync::Arc;
use std::time::{Duration, Instant};

use busch_web::{App, Error, OnlineConfig, ServerHandle, TlsConfig, WebConfig};
use common::{TOKEN, config, short_protocol};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio_rustls::TlsConnector;
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, ServerName};
use tokio_rustls::rustls::{self, ClientConfig, RootCertStore};

const REQUEST: &[u8] = b"GET /api/scene HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n";

/// A self-signed certificate for "localhost" and 127.0.0.1 and its key, as PEM files in `dir`.
fn certificate(dir: &Path) -> (PathBuf, PathBuf, String) {
    let rcgen::CertifiedKey { cert, signing_key } =
        rcgen::generate_simple_self_signed(vec!["localhost".to_string(), "127.0.0.1".to_string()])
            .expect("a certificate");
    let (cert_path, key_path) = (dir.join("cert.pem"), dir.join("key.pem"));
    std::fs::write(&cert_path, cert.pem()).unwrap();
    std::fs::write(&key_path, signing_key.serialize_pem()).unwrap();
    (cert_path, key_path, cert.pem())
}

fn tls_config(dir: &Path, cert: PathBuf, key: PathBuf) -> WebConfig {
    WebConfig {
        online: OnlineConfig {
            tls: Some(TlsConfig { cert, key }),
            ..Default::default()
        },
        ..config(dir, short_protocol())
    }
}

fn client_config(cert_pem: &str) -> Arc<ClientConfig> {
    let mut roots = RootCertStore::empty();
    let der = CertificateDer::from_pem_slice(cert_pem.as_bytes()).expect("the certificate's PEM");
    roots.add(der).expect("a root");
    // ring, as the server (rustls marks it deprecated only for its missing post-quantum kx).
    #[allow(deprecated)]
    let provider = rustls::crypto::ring::default_provider();
    Arc::new(
        ClientConfig::builder_with_provider(Arc::new(provider))
            .with_safe_default_protocol_versions()
            .expect("protocol versions")
            .with_root_certificates(roots)
            .with_no_client_auth(),
    )
}

async fn write_all<S: AsyncWrite + Unpin>(s: &mut S, mut buf: &[u8]) -> std::io::Result<()> {
    while !buf.is_empty() {
        let n = poll_fn(|cx| Pin::new(&mut *s).poll_write(cx, buf)).await?;
        if n == 0 {
            return Err(std::io::ErrorKind::WriteZero.into());
        }
        buf = &buf[n..];
    }
    poll_fn(|cx| Pin::new(&mut *s).poll_flush(cx)).await
}

/// Everything until the peer closes (a close without TLS close_notify ends it too).
async fn read_to_end<S: AsyncRead + Unpin>(s: &mut S) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut chunk = vec![0u8; 16 * 1024];
    loop {
        let mut rb = ReadBuf::new(&mut chunk);
        match poll_fn(|cx| Pin::new(&mut *s).poll_read(cx, &mut rb)).await {
            Ok(()) if rb.filled().is_empty() => return Ok(out),
            Ok(()) => out.extend_from_slice(rb.filled()),
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof && !out.is_empty() => {
                return Ok(out);
            }
            Err(e) => return Err(e),
        }
    }
}

/// `GET /api/scene` over TLS to `addr` (server name "localhost"): the whole response.
async fn tls_get(addr: SocketAddr, cfg: Arc<ClientConfig>) -> std::io::Result<String> {
    tls_get_from(None, addr, cfg).await
}

/// [`tls_get`] from the local address `from` (another loopback address: 127.0.0.2, …).
async fn tls_get_from(
    from: Option<std::net::IpAddr>,
    addr: SocketAddr,
    cfg: Arc<ClientConfig>,
) -> std::io::Result<String> {
    let tcp = match from {
        None => tokio::net::TcpStream::connect(addr).await?,
        Some(ip) => {
            let s = tokio::net::TcpSocket::new_v4()?;
            s.bind(SocketAddr::new(ip, 0))?;
            s.connect(addr).await?
        }
    };
    let name = ServerName::try_from("localhost").expect("a server name");
    let mut tls = TlsConnector::from(cfg).connect(name, tcp).await?;
    write_all(&mut tls, REQUEST).await?;
    let bytes = read_to_end(&mut tls).await?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("a runtime")
}

/// The status line's code and the body of an HTTP/1.1 response.
fn status_and_body(response: &str) -> (u16, &str) {
    let (head, body) = response.split_once("\r\n\r\n").expect("a header block");
    let code = head
        .strip_prefix("HTTP/1.1 ")
        .and_then(|r| r.get(..3))
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("a status line: {head}"));
    (code, body)
}

fn start_tls(dir: &Path) -> (ServerHandle, Arc<ClientConfig>) {
    let (cert, key, pem) = certificate(dir);
    let app = App::new(tls_config(dir, cert, key), TOKEN.into()).expect("app");
    let server = ServerHandle::start(app).expect("a TLS server");
    (server, client_config(&pem))
}

#[test]
fn the_api_is_served_over_tls_and_plain_http_gets_no_answer() {
    let dir = tempfile::tempdir().unwrap();
    let (server, cfg) = start_tls(dir.path());
    let rt = runtime();
    let response = rt
        .block_on(async {
            tokio::time::timeout(Duration::from_secs(10), tls_get(server.addr(), cfg.clone())).await
        })
        .expect("within 10 s")
        .expect("a TLS response");
    let (code, body) = status_and_body(&response);
    assert_eq!(code, 200, "{response}");
    let scene: serde_json::Value = serde_json::from_str(body).expect("JSON");
    assert!(
        scene["link_names"]
            .as_array()
            .is_some_and(|l| l.iter().any(|n| n == "panda_hand_tcp")),
        "{body}"
    );
    // Twice: the server serves more than one connection.
    let again = rt
        .block_on(async {
            tokio::time::timeout(Duration::from_secs(10), tls_get(server.addr(), cfg)).await
        })
        .expect("within 10 s")
        .expect("a TLS response");
    assert_eq!(status_and_body(&again).0, 200);

    // Plain HTTP to the TLS port: no HTTP answer (at most a TLS alert), then the close.
    let mut tcp = std::net::TcpStream::connect(server.addr()).unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    tcp.write_all(REQUEST).unwrap();
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        match tcp.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
        }
    }
    let text = String::from_utf8_lossy(&got);
    assert!(
        !text.contains("HTTP/1.1"),
        "plain HTTP got an answer: {text}"
    );
    assert!(!text.contains("link_names"), "{text}");
    server.stop();
}

#[test]
fn a_key_or_certificate_that_cannot_be_used_is_a_tls_error_naming_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let (cert, key, _) = certificate(dir.path());
    let not_pem = dir.path().join("not-a-key.pem");
    std::fs::write(&not_pem, "this is not a PEM file\n").unwrap();
    let other = tempfile::tempdir().unwrap();
    let (_, other_key, _) = certificate(other.path());
    let missing = dir.path().join("missing.pem");
    let cases = [
        (
            "a key file that is not PEM",
            cert.clone(),
            not_pem.clone(),
            not_pem.clone(),
        ),
        (
            "a certificate file that is not PEM",
            not_pem.clone(),
            key.clone(),
            not_pem.clone(),
        ),
        (
            "a missing key file",
            cert.clone(),
            missing.clone(),
            missing.clone(),
        ),
        (
            "a key of another certificate",
            cert.clone(),
            other_key.clone(),
            other_key.clone(),
        ),
    ];
    for (what, c, k, named) in cases {
        let app = App::new(tls_config(dir.path(), c, k), TOKEN.into()).expect("app");
        match ServerHandle::start(app) {
            Err(e @ Error::Tls { .. }) => {
                let Error::Tls { file, reason } = &e else {
                    unreachable!()
                };
                assert_eq!(file, &named, "{what}: {e}");
                assert!(!reason.is_empty(), "{what}");
                assert!(
                    e.to_string().contains(&named.display().to_string()),
                    "{what}: {e}"
                );
            }
            Err(e) => panic!("{what}: not Error::Tls: {e}"),
            Ok(s) => {
                s.stop();
                panic!("{what}: the server started");
            }
        }
    }
}

#[test]
fn a_client_that_connects_and_says_nothing_holds_up_no_one() {
    let dir = tempfile::tempdir().unwrap();
    let (server, cfg) = start_tls(dir.path());
    // Silent connections from 127.0.0.1, held open: 7 that say nothing and one that starts a
    // handshake and stops halfway (a TLS record header, no body) — the address's 8 handshakes.
    let silent: Vec<std::net::TcpStream> = (0..7)
        .map(|_| std::net::TcpStream::connect(server.addr()).unwrap())
        .collect();
    let mut half = std::net::TcpStream::connect(server.addr()).unwrap();
    half.write_all(&[0x16, 0x03, 0x01, 0x02, 0x00]).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let rt = runtime();
    // A ninth from the same address is closed at once, not queued behind them.
    let t0 = Instant::now();
    let ninth = rt.block_on(async {
        tokio::time::timeout(Duration::from_secs(3), tls_get(server.addr(), cfg.clone())).await
    });
    assert!(
        matches!(ninth, Ok(Err(_))),
        "over the address's limit the connection is closed at once: {ninth:?}"
    );
    assert!(t0.elapsed() < Duration::from_secs(2));
    // Another client (127.0.0.2, also loopback) is served beside them, well within the server's
    // 10 s handshake timeout.
    let t0 = Instant::now();
    let response = rt
        .block_on(async {
            tokio::time::timeout(
                Duration::from_secs(3),
                tls_get_from(
                    Some("127.0.0.2".parse().unwrap()),
                    server.addr(),
                    cfg.clone(),
                ),
            )
            .await
        })
        .expect("served within 3 s while silent clients are connected")
        .expect("a TLS response");
    assert_eq!(status_and_body(&response).0, 200, "{response}");
    eprintln!(
        "TLS request beside 8 stalled connections: {:?}",
        t0.elapsed()
    );
    // Once the silent ones are gone, their address is served again.
    drop(silent);
    drop(half);
    std::thread::sleep(Duration::from_millis(300));
    let again = rt
        .block_on(async {
            tokio::time::timeout(Duration::from_secs(3), tls_get(server.addr(), cfg)).await
        })
        .expect("in time")
        .expect("a TLS response");
    assert_eq!(status_and_body(&again).0, 200);
    server.stop();
}
