//! The HTTP server: the routes are documented on [`router`].
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::connect_info::Connected;
use axum::extract::{ConnectInfo, DefaultBodyLimit, Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};

use crate::api_error::{ApiError, ApiResult};
use crate::app::{App, CreateParticipant, JoinQuery, PressBody, RatingBody};
use crate::assets;
use crate::error::{Error, Result};

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        (
            status,
            [(header::CONTENT_TYPE, "application/json")],
            serde_json::json!({ "error": self.message }).to_string(),
        )
            .into_response()
    }
}

fn json_response(body: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

fn to_json<T: serde::Serialize>(v: &T) -> ApiResult<Response> {
    serde_json::to_string(v)
        .map(json_response)
        .map_err(ApiError::internal)
}

fn participant_key(h: &HeaderMap) -> Option<String> {
    h.get("x-participant-key")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string)
}

fn bearer(h: &HeaderMap) -> Option<String> {
    h.get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::to_string)
}

fn parse<T: serde::de::DeserializeOwned>(body: &Bytes) -> ApiResult<T> {
    serde_json::from_slice(body).map_err(|e| ApiError::malformed(&e))
}

/// Runs `f` on a blocking thread (SQLite, the robot's IK and FK).
async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> ApiResult<T> + Send + 'static,
) -> ApiResult<T> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| ApiError::new(500, format!("worker failed: {e}")))?
}

async fn page(name: &'static str) -> Response {
    let (ct, bytes) = assets::get(name).unwrap_or(("text/plain", b"missing"));
    ([(header::CONTENT_TYPE, ct)], bytes).into_response()
}

async fn asset(Path(name): Path<String>) -> Response {
    match assets::get(&name) {
        Some((ct, bytes)) => (
            [
                (header::CONTENT_TYPE, HeaderValue::from_static(ct)),
                (
                    header::CACHE_CONTROL,
                    HeaderValue::from_static("max-age=3600"),
                ),
            ],
            bytes,
        )
            .into_response(),
        None => ApiError::new(404, format!("no asset `{name}`")).into_response(),
    }
}

async fn scene(State(app): State<Arc<App>>) -> Response {
    json_response(app.scene_json().to_string())
}

async fn watch_scene(State(app): State<Arc<App>>) -> ApiResult<Response> {
    app.watch_scene_json()
        .map(|s| json_response(s.to_string()))
        .ok_or_else(|| ApiError::new(404, "this server runs no watch-and-predict experiment"))
}

/// The address a connection came from (the TCP peer).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Peer(pub(crate) SocketAddr);

impl Connected<axum::serve::IncomingStream<'_, tokio::net::TcpListener>> for Peer {
    fn connect_info(s: axum::serve::IncomingStream<'_, tokio::net::TcpListener>) -> Self {
        Peer(*s.remote_addr())
    }
}

impl Connected<axum::serve::IncomingStream<'_, crate::tls::TlsListener>> for Peer {
    fn connect_info(s: axum::serve::IncomingStream<'_, crate::tls::TlsListener>) -> Self {
        Peer(*s.remote_addr())
    }
}

/// Who the client is: the connection's address, or — when the connection comes from the
/// configured reverse proxy — the last address of `X-Forwarded-For` (the one the proxy added;
/// earlier entries are the client's own claims). A header from anyone else is ignored.
pub(crate) fn client_addr(
    peer: SocketAddr,
    h: &HeaderMap,
    trusted_proxy: Option<IpAddr>,
) -> IpAddr {
    // `::ffff:127.0.0.1` (a dual-stack socket's view of an IPv4 proxy) is the proxy `127.0.0.1`.
    let peer_ip = peer.ip().to_canonical();
    if trusted_proxy.map(|p| p.to_canonical()) == Some(peer_ip) {
        // The last entry only: if it is not an address (`ip` or `ip:port`), the client's own
        // earlier claims are not taken instead; the connection's address is.
        let last = h
            .get_all("x-forwarded-for")
            .iter()
            .next_back()
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.split(',').next_back())
            .map(str::trim);
        if let Some(a) = last.and_then(|a| {
            a.parse::<IpAddr>()
                .ok()
                .or_else(|| a.parse::<SocketAddr>().ok().map(|s| s.ip()))
        }) {
            return a.to_canonical();
        }
    }
    peer_ip
}

async fn join(
    State(app): State<Arc<App>>,
    Path(entry): Path<String>,
    ConnectInfo(peer): ConnectInfo<Peer>,
    h: HeaderMap,
    q: std::result::Result<Query<JoinQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Response> {
    let Query(q) = q.map_err(|e| ApiError::new(400, format!("malformed link: {e}")))?;
    let client = client_addr(peer.0, &h, app.config().online.trusted_proxy);
    let to = blocking(move || app.join(&entry, &q, client)).await?;
    Ok((
        StatusCode::SEE_OTHER,
        [
            (header::LOCATION, to),
            (header::CACHE_CONTROL, "no-store".to_string()),
        ],
    )
        .into_response())
}

async fn rating(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    h: HeaderMap,
    body: Bytes,
) -> ApiResult<Response> {
    let key = participant_key(&h);
    let b: RatingBody = parse(&body)?;
    let v = blocking(move || app.rate(&id, key.as_deref(), &b)).await?;
    to_json(&v)
}

async fn links(State(app): State<Arc<App>>, h: HeaderMap) -> ApiResult<Response> {
    let token = bearer(&h);
    if token.as_deref().is_none_or(|t| !app.is_experimenter(t)) {
        return Err(ApiError::new(401, "experimenter token required"));
    }
    to_json(&serde_json::json!({
        "join": format!("/join/{}?pid=ID", app.entry_key()),
        "prolific": app.prolific_link(),
        "experiment": app.config().online.join_experiment,
    }))
}

async fn status(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    h: HeaderMap,
) -> ApiResult<Response> {
    let key = participant_key(&h);
    let v = blocking(move || app.status(&id, key.as_deref())).await?;
    to_json(&v)
}

/// The most a consent request may carry: nothing, or the empty JSON object.
const MAX_CONSENT_BODY: usize = 16;

async fn consent(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    h: HeaderMap,
    body: Bytes,
) -> ApiResult<Response> {
    // Consent is the act of posting; the request carries no data (at most `{}`).
    let trimmed = body.trim_ascii();
    if body.len() > MAX_CONSENT_BODY || !(trimmed.is_empty() || trimmed == b"{}") {
        return Err(ApiError::new(
            400,
            "a consent request has no body (or `{}`)",
        ));
    }
    let key = participant_key(&h);
    let v = blocking(move || app.consent(&id, key.as_deref())).await?;
    to_json(&v)
}

async fn trial(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    h: HeaderMap,
) -> ApiResult<Response> {
    let key = participant_key(&h);
    let v = blocking(move || app.trial(&id, key.as_deref())).await?;
    Ok(json_response(v.as_ref().clone()))
}

async fn press(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    h: HeaderMap,
    body: Bytes,
) -> ApiResult<Response> {
    let key = participant_key(&h);
    let b: PressBody = parse(&body)?;
    let v = blocking(move || app.press_any(&id, key.as_deref(), &b)).await?;
    to_json(&v)
}

async fn list(State(app): State<Arc<App>>, h: HeaderMap) -> ApiResult<Response> {
    let token = bearer(&h);
    let v = blocking(move || app.progress(token.as_deref())).await?;
    to_json(&v)
}

async fn create(State(app): State<Arc<App>>, h: HeaderMap, body: Bytes) -> ApiResult<Response> {
    let token = bearer(&h);
    // The token is checked before the body is looked at.
    if token.as_deref().is_none_or(|t| !app.is_experimenter(t)) {
        return Err(ApiError::new(401, "experimenter token required"));
    }
    let req = CreateParticipant::from_json(&body)?;
    let v = blocking(move || app.create_participant(token.as_deref(), &req)).await?;
    to_json(&v)
}

async fn export(State(app): State<Arc<App>>, h: HeaderMap, body: Bytes) -> ApiResult<Response> {
    let token = bearer(&h);
    if token.as_deref().is_none_or(|t| !app.is_experimenter(t)) {
        return Err(ApiError::new(401, "experimenter token required"));
    }
    let req: crate::export::ExportRequest = parse(&body)?;
    let v = blocking(move || crate::export::export(&app, &req)).await?;
    to_json(&v)
}

/// The router over `app`.
///
/// The HTTP server (axum on tokio): the participant and experimenter pages, their static assets
/// (three.js vendored, served from the binary) and the JSON API over [`App`].
///
/// | route | who | what |
/// | --- | --- | --- |
/// | `GET /p/{id}?key=K` | participant | the participant page (a watch-and-predict participant is sent on to `/w/{id}`) |
/// | `GET /w/{id}?key=K` | participant | the watch-and-predict page |
/// | `GET /experimenter?token=T` | experimenter | the experimenter page |
/// | `GET /api/scene` | anyone | arm shapes, buttons, keys |
/// | `GET /api/scene/watch` | anyone | watch and predict: arm shapes, table, cubes, keys |
/// | `GET /join/{entry}?PROLIFIC_PID=…&STUDY_ID=…&SESSION_ID=…` (or `?pid=…`) | a recruited participant | 303 to their page (created once per external id) |
/// | `GET /api/p/{id}/status`, `POST /api/p/{id}/consent` | participant (`x-participant-key`) | progress, consent |
/// | `GET /api/p/{id}/trial` | participant | the current trial's motion |
/// | `POST /api/p/{id}/press` | participant | `{trial, pressed, t_subject, onset_epoch_ms, source}` |
/// | `POST /api/p/{id}/rating` | participant (watch and predict) | `{trial, rating}` (1–7) |
/// | `GET/POST /api/exp/participants` | experimenter (`authorization: Bearer T`) | list / create |
/// | `POST /api/exp/export` | experimenter | trials.json, summary.json, tables.txt, figures |
/// | `GET /api/exp/links` | experimenter | the recruitment links (generic and Prolific) |
pub fn router(app: Arc<App>) -> Router {
    let limit = app.config().max_body_bytes;
    Router::new()
        .route("/", get(|| page("index.html")))
        .route("/p/{id}", get(|| page("participant.html")))
        .route("/w/{id}", get(|| page("watch.html")))
        .route("/experimenter", get(|| page("experimenter.html")))
        .route("/assets/{*name}", get(asset))
        .route("/api/scene", get(scene))
        .route("/api/scene/watch", get(watch_scene))
        .route("/join/{entry}", get(join))
        .route("/api/p/{id}/rating", post(rating))
        .route("/api/exp/links", get(links))
        .route("/api/p/{id}/status", get(status))
        .route("/api/p/{id}/consent", post(consent))
        .route("/api/p/{id}/trial", get(trial))
        .route("/api/p/{id}/press", post(press))
        .route("/api/exp/participants", get(list).post(create))
        .route("/api/exp/export", post(export))
        .layer(DefaultBodyLimit::max(limit))
        .with_state(app)
}

/// A running server on its own tokio runtime (a background thread): start, address, stop.
#[derive(Debug)]
pub struct ServerHandle {
    addr: SocketAddr,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
    app: Arc<App>,
}

impl ServerHandle {
    /// Opens the database, binds `app.config().addr` (port 0: any free port) and serves.
    pub fn start(app: App) -> Result<Self> {
        let app = Arc::new(app);
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(|source| Error::Io {
                what: "starting the tokio runtime".into(),
                source,
            })?;
        let bind = app.config().addr;
        let listener = rt
            .block_on(tokio::net::TcpListener::bind(bind))
            .map_err(|source| Error::Io {
                what: format!("binding {bind}"),
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| Error::Io {
            what: "local address".into(),
            source,
        })?;
        let tls = match &app.config().online.tls {
            Some(t) => Some(crate::tls::server_config(t)?),
            None => None,
        };
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let router = router(app.clone());
        let thread = std::thread::spawn(move || {
            rt.block_on(async move {
                let shutdown = async move {
                    let _ = rx.await;
                };
                match tls {
                    None => {
                        let _ = axum::serve(
                            listener,
                            router.into_make_service_with_connect_info::<Peer>(),
                        )
                        .with_graceful_shutdown(shutdown)
                        .await;
                    }
                    Some(cfg) => {
                        let Ok(listener) = crate::tls::TlsListener::new(listener, cfg) else {
                            return;
                        };
                        let _ = axum::serve(
                            listener,
                            router.into_make_service_with_connect_info::<Peer>(),
                        )
                        .with_graceful_shutdown(shutdown)
                        .await;
                    }
                }
            });
            // Open connections are dropped with the runtime.
            rt.shutdown_background();
        });
        Ok(Self {
            addr,
            shutdown: Some(tx),
            thread: Some(thread),
            app,
        })
    }

    /// The bound address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The app (for in-process checks).
    pub fn app(&self) -> &Arc<App> {
        &self.app
    }

    /// Stops accepting, lets running requests finish, and joins the server thread.
    pub fn stop(mut self) {
        self.stop_inner();
    }

    fn stop_inner(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    /// Blocks until the server stops (Ctrl-C in the example).
    pub fn wait(mut self) {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for ServerHandle {
    fn drop(&mut self) {
        self.stop_inner();
    }
}
