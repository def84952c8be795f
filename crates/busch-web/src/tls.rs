//! HTTPS served directly (`online.tls`): rustls with the ring provider, given to this server's
//! config only (no process-wide default provider is installed). Handshakes run concurrently, each
//! within [`HANDSHAKE_TIMEOUT`], at most [`MAX_HANDSHAKES_PER_CLIENT`] from one address and
//! [`MAX_HANDSHAKES`] in all; a connection over either limit is closed at once, and the accept
//! loop never waits for a handshake, so clients that connect and say nothing hold up only
//! themselves (one address cannot take the server's handshake slots).

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Semaphore, mpsc};
use tokio_rustls::TlsAcceptor;
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tokio_rustls::rustls::{self, ServerConfig};
use tokio_rustls::server::TlsStream;

use crate::config::TlsConfig;
use crate::error::{Error, Result};

/// Handshakes in progress at most.
pub(crate) const MAX_HANDSHAKES: usize = 256;
/// Handshakes in progress at most from one client address.
pub(crate) const MAX_HANDSHAKES_PER_CLIENT: usize = 8;
/// The longest a handshake may take.
pub(crate) const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

fn tls_error(file: &std::path::Path, reason: impl std::fmt::Display) -> Error {
    Error::Tls {
        file: file.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// The server's TLS configuration from the PEM files of `tls`.
pub(crate) fn server_config(tls: &TlsConfig) -> Result<Arc<ServerConfig>> {
    let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(&tls.cert)
        .map_err(|e| tls_error(&tls.cert, e))?
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| tls_error(&tls.cert, e))?;
    if certs.is_empty() {
        return Err(tls_error(&tls.cert, "no certificate in the file"));
    }
    let key = PrivateKeyDer::from_pem_file(&tls.key).map_err(|e| tls_error(&tls.key, e))?;
    // ring rather than aws-lc-rs: no C/cmake build on the lab's machine. rustls marks ring's
    // provider deprecated only for its missing post-quantum key exchange.
    #[allow(deprecated)]
    let provider = rustls::crypto::ring::default_provider();
    let cfg = ServerConfig::builder_with_provider(Arc::new(provider))
        .with_safe_default_protocol_versions()
        .map_err(|e| tls_error(&tls.cert, e))?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .map_err(|e| tls_error(&tls.key, format!("certificate and key: {e}")))?;
    Ok(Arc::new(cfg))
}

/// A listener whose connections are TLS streams (for `axum::serve`).
#[derive(Debug)]
pub(crate) struct TlsListener {
    rx: mpsc::Receiver<(TlsStream<TcpStream>, SocketAddr)>,
    local: SocketAddr,
}

impl TlsListener {
    /// Starts accepting on `tcp` (inside a tokio runtime).
    pub(crate) fn new(tcp: TcpListener, cfg: Arc<ServerConfig>) -> std::io::Result<Self> {
        let local = tcp.local_addr()?;
        let acceptor = TlsAcceptor::from(cfg);
        let (tx, rx) = mpsc::channel(64);
        let permits = Arc::new(Semaphore::new(MAX_HANDSHAKES));
        let per_client: Arc<Mutex<HashMap<IpAddr, usize>>> = Arc::default();
        tokio::spawn(async move {
            loop {
                let (stream, addr) = match tcp.accept().await {
                    Ok(c) => c,
                    Err(_) => {
                        tokio::time::sleep(Duration::from_millis(50)).await;
                        continue;
                    }
                };
                // Over a limit: closed at once (dropped), the loop goes on accepting.
                let Ok(permit) = permits.clone().try_acquire_owned() else {
                    continue;
                };
                let ip = addr.ip().to_canonical();
                {
                    let Ok(mut m) = per_client.lock() else { return };
                    let n = m.entry(ip).or_insert(0);
                    if *n >= MAX_HANDSHAKES_PER_CLIENT {
                        continue;
                    }
                    *n += 1;
                }
                let (acceptor, done, per_client) =
                    (acceptor.clone(), tx.clone(), per_client.clone());
                tokio::spawn(async move {
                    let _permit = permit;
                    let r = tokio::time::timeout(HANDSHAKE_TIMEOUT, acceptor.accept(stream)).await;
                    if let Ok(mut m) = per_client.lock()
                        && let Some(n) = m.get_mut(&ip)
                    {
                        *n -= 1;
                        if *n == 0 {
                            m.remove(&ip);
                        }
                    }
                    if let Ok(Ok(s)) = r {
                        let _ = done.send((s, addr)).await;
                    }
                });
                if tx.is_closed() {
                    return;
                }
            }
        });
        Ok(Self { rx, local })
    }
}

impl axum::serve::Listener for TlsListener {
    type Io = TlsStream<TcpStream>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        match self.rx.recv().await {
            Some(c) => c,
            // The accept task ended (the runtime is shutting down): wait for the shutdown.
            None => std::future::pending().await,
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        Ok(self.local)
    }
}
