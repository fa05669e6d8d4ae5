//! The `taskspace.v1.Bridge` service: handlers validate and convert (through
//! `taskspace_proto::sim`), run the physics on a blocking thread under the world's own mutex,
//! and respond. Worlds are independent: pushes in different worlds run in parallel.
//!
//! Worlds live in a [`WorldTable`]: random ids, a cap per client and in all, a budget of objects
//! over all live worlds, and expiry after an idle TTL. Every call answers by its client's
//! deadline with DEADLINE_EXCEEDED (never tonic's own CANCELLED "Timeout expired"): see
//! [`DEADLINE_MARGIN`].

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::metrics::BridgeMetrics;
use crate::worlds::{Lease, TableLimits, WorldTable, WorldTally};
use taskspace_physics::{StepBound, World};
use taskspace_proto::deadline::request_timeout;
use taskspace_proto::error::clip as conv_clip;
use taskspace_proto::sim::{
    self as conv, ApplyPrimitive, ApplyTipPath, Capture, CreateWorld, Observe, ResetWorld,
    SimRequestError,
};
use taskspace_proto::v1;
use taskspace_serving::transport::Arrival;
use tonic::{Request, Response, Status};
use tracing::{Instrument, debug, info, info_span};

/// Most worlds one server holds at once, unless configured otherwise.
pub const DEFAULT_MAX_WORLDS: usize = 256;
/// Most worlds one client (one IP address) holds at once, unless configured otherwise.
pub const DEFAULT_MAX_WORLDS_PER_CLIENT: usize = 32;
/// Most objects over all live worlds, unless configured otherwise: admission by size. A world
/// costs ≈ 85 KB per object (a 500-disk world ≈ 42 MB resident, measured by
/// `examples/world_memory.rs` with `/proc/self/statm` around creating such worlds), so 20 000
/// objects bound the worlds to ≈ 1.7 GB whatever the other limits (256 worlds × 500 objects
/// would be 128 000, ≈ 10.9 GB).
pub const DEFAULT_MAX_WORLD_OBJECTS: usize = 20_000;
/// Idle time after which a world is removed, unless configured otherwise: every call on a
/// world restarts it, so a client that dies holding worlds frees them within this time.
pub const DEFAULT_WORLD_TTL: Duration = Duration::from_secs(300);
/// How much earlier than the client's deadline (`grpc-timeout`, from the call's [`Arrival`]) a
/// handler answers DEADLINE_EXCEEDED itself, saying what state the call left: two ticks before
/// the transport's guard (`taskspace_serving::transport::Guard`), the backstop that answers at the
/// deadline for a call still arriving. A deadline shorter than this is answered
/// DEADLINE_EXCEEDED at once, before any work.
pub const DEADLINE_MARGIN: Duration = Duration::from_millis(2);
/// Most objects in one world's scene, unless configured otherwise.
pub const MAX_OBJECTS: usize = 500;
/// Most waypoints in one tip path, unless configured otherwise.
pub const MAX_WAYPOINTS: usize = 10_000;
/// Largest request message, bytes, unless configured otherwise.
pub const MAX_MESSAGE_BYTES: usize = 4 * 1024 * 1024;
/// Longest push one call may simulate, seconds, unless configured otherwise: a default 5 cm
/// push at 5 cm/s lasts 1.1 s, the slowest the tip-speed check of a recorded push allows
/// are a few seconds.
pub const MAX_SIM_SECONDS: f64 = 60.0;
pub use taskspace_proto::sim::DEFAULT_MAX_POLYGON_POINTS as MAX_POLYGON_POINTS;

/// What one Bridge server accepts.
#[derive(Clone, Debug)]
pub struct SimLimits {
    /// Worlds held at once; one more is refused with RESOURCE_EXHAUSTED until one is closed.
    pub max_worlds: usize,
    /// Objects in one scene (INVALID_ARGUMENT beyond: retrying cannot help).
    pub max_objects: usize,
    /// Waypoints in one tip path (INVALID_ARGUMENT beyond).
    pub max_waypoints: usize,
    /// Largest request message, bytes.
    pub max_message_bytes: usize,
    /// Longest tip path one push may simulate, seconds (INVALID_ARGUMENT beyond, naming
    /// `settings.push_speed`, `distance` or the last waypoint's time).
    pub max_sim_seconds: f64,
    /// Most points of one polygon (INVALID_ARGUMENT beyond).
    pub max_polygon_points: usize,
    /// Worlds one client (keyed by its IP address) holds at once; one more is refused with
    /// RESOURCE_EXHAUSTED naming this cap.
    pub max_worlds_per_client: usize,
    /// Objects over all live worlds (memory grows with them); a world that would go beyond is
    /// refused with RESOURCE_EXHAUSTED saying the budget, used and asked. Also bounds one
    /// scene (INVALID_ARGUMENT beyond, like `max_objects`).
    pub max_world_objects: usize,
    /// Idle time after which a world is removed (then NOT_FOUND, "expired"); every call on it
    /// restarts the time. `None` (or zero): worlds never expire.
    pub world_ttl: Option<Duration>,
}

impl Default for SimLimits {
    fn default() -> Self {
        SimLimits {
            max_worlds: DEFAULT_MAX_WORLDS,
            max_objects: MAX_OBJECTS,
            max_waypoints: MAX_WAYPOINTS,
            max_message_bytes: MAX_MESSAGE_BYTES,
            max_sim_seconds: MAX_SIM_SECONDS,
            max_polygon_points: MAX_POLYGON_POINTS,
            max_worlds_per_client: DEFAULT_MAX_WORLDS_PER_CLIENT,
            max_world_objects: DEFAULT_MAX_WORLD_OBJECTS,
            world_ttl: Some(DEFAULT_WORLD_TTL),
        }
    }
}

impl SimLimits {
    fn table(&self) -> TableLimits {
        TableLimits {
            max_worlds: self.max_worlds,
            max_worlds_per_client: self.max_worlds_per_client,
            max_world_objects: self.max_world_objects,
            ttl: self.world_ttl,
        }
    }
}

/// What a push stopped by its deadline leaves (the proto's contract on ApplyPrimitive).
const PART_PUSHED: &str = "the push may have started, so the world may be part-pushed: Observe before retrying (Observe waits for the stopped push and shows where it left the objects)";

/// The Bridge service: a table of worlds by id, and its push figures.
#[derive(Debug)]
pub struct BridgeService {
    worlds: WorldTable,
    limits: SimLimits,
    shutdown: Arc<AtomicBool>,
    metrics: BridgeMetrics,
}

/// When a call must have answered: the client's deadline less [`DEADLINE_MARGIN`], counted
/// from its [`Arrival`] (or now, unstamped); `None` without a deadline.
fn deadline<T>(request: &Request<T>) -> Option<Instant> {
    let arrived = request
        .extensions()
        .get::<Arrival>()
        .map_or_else(Instant::now, |a| a.0);
    let timeout = request_timeout(request)?;
    let at = (arrived + timeout).checked_sub(DEADLINE_MARGIN);
    Some(at.map_or(arrived, |at| at.max(arrived)))
}

/// Runs `work` until `deadline`: DEADLINE_EXCEEDED at once if it has passed (nothing done),
/// or when it passes (`work` is dropped, which stops its push at the next step; `after` says
/// what state that leaves).
async fn by_deadline<T>(
    deadline: Option<Instant>,
    after: &str,
    work: impl Future<Output = Result<T, SimRequestError>>,
) -> Result<T, SimRequestError> {
    let Some(at) = deadline else {
        return work.await;
    };
    if Instant::now() >= at {
        return Err(SimRequestError::DeadlineExceeded(
            "the client's deadline (grpc-timeout) leaves no time to answer; nothing was done"
                .into(),
        ));
    }
    tokio::time::timeout_at(at.into(), work)
        .await
        .unwrap_or_else(|_| {
            Err(SimRequestError::DeadlineExceeded(format!(
                "the client's deadline (grpc-timeout) passed before the call finished; {after}"
            )))
        })
}

/// The key of a client's per-client cap: its IP address (`local` when not over TCP).
fn client_key<T>(request: &Request<T>) -> String {
    request
        .remote_addr()
        .map_or_else(|| "local".into(), |a| a.ip().to_canonical().to_string())
}

/// Sets its flag when dropped: held by a handler's future, so a push whose client went away
/// (cancelled, or tonic's own `grpc-timeout` dropped the call) stops at its next step.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

impl Default for BridgeService {
    fn default() -> Self {
        Self::new(DEFAULT_MAX_WORLDS)
    }
}

impl BridgeService {
    /// A service holding at most `max_worlds` worlds.
    pub fn new(max_worlds: usize) -> Self {
        Self::with_limits(SimLimits {
            max_worlds,
            ..SimLimits::default()
        })
    }

    /// A service enforcing `limits`.
    pub fn with_limits(limits: SimLimits) -> Self {
        Self {
            worlds: WorldTable::new(limits.table()),
            limits,
            shutdown: Arc::new(AtomicBool::new(false)),
            metrics: BridgeMetrics::default(),
        }
    }

    /// The limits this service enforces.
    pub fn limits(&self) -> &SimLimits {
        &self.limits
    }

    /// The push figures this service keeps (registered by `serve_with_metrics`).
    pub fn metrics(&self) -> &BridgeMetrics {
        &self.metrics
    }

    /// Worlds created, closed and expired so far.
    pub fn world_tally(&self) -> WorldTally {
        self.worlds.tally()
    }

    /// Worlds alive: in the table, or closed or expired but still held by a call finishing
    /// (a closed world's memory is handed back once this counts it out).
    pub fn live_worlds(&self) -> usize {
        self.worlds.live()
    }

    /// Removes the worlds idle beyond the TTL that no call holds (also done on each
    /// CreateWorld and by [`sweep_idle`]); how many it removed.
    pub fn sweep(&self) -> usize {
        let n = self.worlds.sweep();
        if n > 0 {
            info!(expired = n, "idle worlds removed");
            self.metrics.activity().moved();
        }
        n
    }

    /// Returns once `ready` holds of this service, looked at again each time a push starts
    /// or is answered and each time the sweep expires worlds ([`BridgeMetrics::pushes_running`],
    /// [`world_tally`](Self::world_tally)): for a caller that must know the bridge got there
    /// without polling. Bound it with a timeout where the state may never come.
    pub async fn wait_until(&self, ready: impl Fn(&Self) -> bool) {
        self.metrics.activity().until(|| ready(self)).await;
    }

    /// Stops every running push at its next step (they answer UNAVAILABLE) and every later
    /// one before it starts: called when the server begins shutting down, so that draining
    /// in-flight calls does not wait for long pushes.
    pub fn stop_pushes(&self) {
        self.shutdown.store(true, Ordering::Relaxed);
    }

    /// The flag [`BridgeService::stop_pushes`] sets.
    pub fn shutdown_flag(&self) -> Arc<AtomicBool> {
        self.shutdown.clone()
    }

    fn check_size(&self, scene: Option<&v1::Scene>) -> Result<(), SimRequestError> {
        let n = scene.map_or(0, |s| s.objects.len());
        let max = self
            .limits
            .max_objects
            .min(self.worlds.limits().max_world_objects);
        if n > max {
            return Err(SimRequestError::Invalid {
                field: "scene.objects".into(),
                reason: format!("at most {max} objects on this server, got {n}"),
            });
        }
        conv::check_polygon_points(scene, self.limits.max_polygon_points)
    }

    /// A world's settings must allow a push within the bound of simulated time.
    fn check_push_time(
        &self,
        settings: &taskspace_physics::WorldSettings,
    ) -> Result<(), SimRequestError> {
        let secs = World::push_duration(settings);
        let max = self.limits.max_sim_seconds;
        if secs > max {
            return Err(SimRequestError::Invalid {
                field: "settings.push_speed".into(),
                reason: format!(
                    "a {} m push at {} m/s lasts {secs:.4e} s simulated, more than this server's limit of {max} s",
                    settings.push_distance, settings.push_speed
                ),
            });
        }
        Ok(())
    }

    /// The bound of one push (and of a new or reset world's settling, which ignores the
    /// simulated-time limit): the server's simulated-time limit, the client's deadline, the
    /// handler's cancel flag and the server's shutdown flag.
    fn bound<T>(&self, request: &Request<T>, cancel: &CancelOnDrop) -> StepBound {
        StepBound {
            max_sim_s: Some(self.limits.max_sim_seconds),
            deadline: deadline(request),
            cancel: Some(cancel.0.clone()),
            shutdown: Some(self.shutdown.clone()),
        }
    }

    fn check_waypoints(&self, n: usize) -> Result<(), SimRequestError> {
        let max = self.limits.max_waypoints;
        if n > max {
            return Err(SimRequestError::Invalid {
                field: "waypoints".into(),
                reason: format!("at most {max} waypoints on this server, got {n}"),
            });
        }
        Ok(())
    }

    fn world(&self, id: &str) -> Result<Lease, SimRequestError> {
        self.worlds.get(&conv::world_id(id)?)
    }
}

/// Sweeps `service`'s idle worlds every quarter of its TTL (between 50 ms and 30 s) until the
/// service is dropped: a dead client's worlds go even if no one calls the bridge again.
pub async fn sweep_idle(service: std::sync::Weak<BridgeService>) {
    let Some(ttl) = service.upgrade().and_then(|s| s.limits.world_ttl) else {
        return;
    };
    let every = (ttl / 4).clamp(Duration::from_millis(50), Duration::from_secs(30));
    let mut tick = tokio::time::interval(every);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        match service.upgrade() {
            Some(s) => {
                s.sweep();
            }
            None => return,
        }
    }
}

/// Runs `f` on the world on a blocking thread (the lease ends, restarting the world's idle
/// time, when `f` returns).
async fn with_world<T: Send + 'static>(
    lease: Lease,
    f: impl FnOnce(&mut World) -> Result<T, SimRequestError> + Send + 'static,
) -> Result<T, SimRequestError> {
    let span = tracing::Span::current();
    tokio::task::spawn_blocking(move || {
        let _entered = span.enter();
        let mut w = lease
            .world()
            .lock()
            .map_err(|_| SimRequestError::Internal("a push in this world panicked".into()))?;
        f(&mut w)
    })
    .await
    .map_err(|e| SimRequestError::Internal(format!("physics worker failed: {e}")))?
}

impl BridgeService {
    /// Validates, admits (by count, per client and by objects), settles the new world on a
    /// blocking thread and puts it in the table.
    async fn create(
        &self,
        client: String,
        msg: v1::CreateWorldRequest,
        bound: StepBound,
    ) -> Result<Response<v1::CreateWorldResponse>, SimRequestError> {
        self.check_size(msg.scene.as_ref())?;
        let CreateWorld { scene, settings } = CreateWorld::try_from(&msg)?;
        self.check_push_time(&settings)?;
        let room = self.worlds.reserve(&client, scene.objects.len())?;
        let (world, observation) = tokio::task::spawn_blocking(move || {
            World::new(scene, settings, &bound).map(|mut w| {
                let o = w.observe();
                (w, o)
            })
        })
        .await
        .map_err(|e| SimRequestError::Internal(format!("physics worker failed: {e}")))??;
        let id = room.insert(world)?;
        tracing::Span::current().record("world_id", id.as_str());
        info!(%client, "created");
        Ok(Response::new(v1::CreateWorldResponse {
            world_id: id,
            observation: Some(conv::observation_to(&observation)),
        }))
    }
}

#[tonic::async_trait]
impl v1::bridge_server::Bridge for BridgeService {
    async fn create_world(
        &self,
        request: Request<v1::CreateWorldRequest>,
    ) -> Result<Response<v1::CreateWorldResponse>, Status> {
        // The settling runs within the client's deadline and stops if it goes away (the guard
        // lives in the handler's future).
        let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
        let bound = self.bound(&request, &cancel);
        let by = deadline(&request);
        let client = client_key(&request);
        let msg = request.into_inner();
        let span = info_span!(
            "create_world",
            objects = msg.scene.as_ref().map_or(0, |s| s.objects.len()),
            world_id = tracing::field::Empty
        );
        let _cancel = cancel;
        let after = "no world was created";
        by_deadline(by, after, self.create(client, msg, bound))
            .instrument(span)
            .await
            .map_err(Status::from)
    }

    async fn reset_world(
        &self,
        request: Request<v1::ResetWorldRequest>,
    ) -> Result<Response<v1::Observation>, Status> {
        let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
        let bound = self.bound(&request, &cancel);
        let by = deadline(&request);
        let msg = request.into_inner();
        let span = info_span!("reset_world", world_id = %conv_clip(&msg.world_id));
        let work = async move {
            let _cancel = cancel;
            self.check_size(msg.scene.as_ref())?;
            let ResetWorld {
                world_id,
                scene,
                seed,
            } = ResetWorld::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let o = with_world(world, move |w| {
                w.reset(scene, seed, &bound)?;
                Ok(w.observe())
            })
            .await?;
            Ok(Response::new(conv::observation_to(&o)))
        };
        let after = "the reset may have started: Observe before relying on the world";
        by_deadline(by, after, work)
            .instrument(span)
            .await
            .map_err(Status::from)
    }

    async fn observe(
        &self,
        request: Request<v1::ObserveRequest>,
    ) -> Result<Response<v1::Observation>, Status> {
        let by = deadline(&request);
        let msg = request.into_inner();
        let span = info_span!("observe", world_id = %conv_clip(&msg.world_id), ground_truth = msg.ground_truth);
        let work = async move {
            let Observe {
                world_id,
                ground_truth,
            } = Observe::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let o = with_world(world, move |w| {
                Ok(if ground_truth { w.truth() } else { w.observe() })
            })
            .await?;
            Ok(Response::new(conv::observation_to(&o)))
        };
        by_deadline(by, "nothing changed", work)
            .instrument(span)
            .await
            .map_err(Status::from)
    }

    async fn capture(
        &self,
        request: Request<v1::CaptureRequest>,
    ) -> Result<Response<v1::CameraFrame>, Status> {
        let by = deadline(&request);
        let msg = request.into_inner();
        let span = info_span!("capture", world_id = %conv_clip(&msg.world_id));
        let work = async move {
            let Capture {
                world_id,
                pixel_size,
            } = Capture::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let (frame, t) = with_world(world, move |w| {
                let frame = w.capture(pixel_size)?;
                Ok((frame, w.sim_time()))
            })
            .await?;
            debug!(width = frame.width, height = frame.height, "captured");
            Ok(Response::new(taskspace_proto::frame::frame_to(frame, t)))
        };
        by_deadline(by, "nothing changed", work)
            .instrument(span)
            .await
            .map_err(Status::from)
    }

    async fn apply_primitive(
        &self,
        request: Request<v1::ApplyPrimitiveRequest>,
    ) -> Result<Response<v1::PushOutcome>, Status> {
        let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
        let bound = self.bound(&request, &cancel);
        let by = deadline(&request);
        let msg = request.into_inner();
        let span = info_span!(
            "apply_primitive",
            world_id = %conv_clip(&msg.world_id),
            object_id = %conv_clip(&msg.object_id),
            primitive = msg.primitive
        );
        let work = async move {
            let ApplyPrimitive {
                world_id,
                object_id,
                primitive,
                distance,
            } = ApplyPrimitive::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let out = with_world(world, move |w| {
                Ok(w.apply_primitive(&object_id, primitive, distance, &bound)?)
            })
            .await?;
            drop(cancel);
            debug!(cpu_ms = out.cpu_s * 1e3, "pushed");
            Ok(Response::new(conv::outcome_to(&out)))
        };
        let push = self.metrics.push();
        let r = by_deadline(by, PART_PUSHED, work)
            .instrument(span)
            .await
            .map_err(Status::from);
        push.ended(&r);
        r
    }

    async fn apply_tip_path(
        &self,
        request: Request<v1::ApplyTipPathRequest>,
    ) -> Result<Response<v1::PushOutcome>, Status> {
        let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
        let bound = self.bound(&request, &cancel);
        let by = deadline(&request);
        let msg = request.into_inner();
        let span = info_span!(
            "apply_tip_path",
            world_id = %conv_clip(&msg.world_id),
            waypoints = msg.waypoints.len()
        );
        let work = async move {
            self.check_waypoints(msg.waypoints.len())?;
            let ApplyTipPath {
                world_id,
                path,
                object_id,
            } = ApplyTipPath::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let out = with_world(world, move |w| {
                Ok(w.apply_tip_path(&path, object_id.as_deref(), &bound)?)
            })
            .await?;
            drop(cancel);
            debug!(cpu_ms = out.cpu_s * 1e3, "pushed");
            Ok(Response::new(conv::outcome_to(&out)))
        };
        let push = self.metrics.push();
        let r = by_deadline(by, PART_PUSHED, work)
            .instrument(span)
            .await
            .map_err(Status::from);
        push.ended(&r);
        r
    }

    async fn close_world(
        &self,
        request: Request<v1::CloseWorldRequest>,
    ) -> Result<Response<v1::CloseWorldResponse>, Status> {
        let by = deadline(&request);
        let v1::CloseWorldRequest { world_id } = request.into_inner();
        let span = info_span!("close_world", world_id = %conv_clip(&world_id));
        let work = async move {
            self.worlds.remove(&conv::world_id(&world_id)?)?;
            info!("closed");
            Ok(Response::new(v1::CloseWorldResponse {}))
        };
        by_deadline(by, "the world was not closed", work)
            .instrument(span)
            .await
            .map_err(Status::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use taskspace_proto::v1::bridge_server::Bridge;

    fn one_disk() -> v1::CreateWorldRequest {
        let d = taskspace_proto::fixtures::disk("d", 0.02, 0.5, 0.5);
        v1::CreateWorldRequest {
            scene: Some(taskspace_proto::fixtures::scene(1.0, 1.0, vec![d])),
            settings: None,
        }
    }

    async fn create(s: &BridgeService) -> String {
        let r = s.create_world(Request::new(one_disk())).await.unwrap();
        r.into_inner().world_id
    }

    // Issue 25, row 6: a closed or expired world must be dropped, not kept by anything.
    #[tokio::test]
    async fn closing_or_expiring_a_world_drops_it() {
        let s = BridgeService::with_limits(SimLimits {
            world_ttl: Some(Duration::from_millis(50)),
            ..SimLimits::default()
        });
        let w = create(&s).await;
        s.observe(Request::new(v1::ObserveRequest {
            ground_truth: false,
            world_id: w.clone(),
        }))
        .await
        .unwrap();
        assert_eq!(s.live_worlds(), 1);
        s.close_world(Request::new(v1::CloseWorldRequest { world_id: w }))
            .await
            .unwrap();
        assert_eq!(s.live_worlds(), 0, "closing drops the world");
        create(&s).await;
        create(&s).await;
        assert_eq!(s.live_worlds(), 2);
        tokio::time::sleep(Duration::from_millis(120)).await;
        assert_eq!(s.sweep(), 2);
        assert_eq!(s.live_worlds(), 0, "expiring drops the worlds");
    }

    // Issue 25, row 5: without a TCP peer (in process) every call is the one client "local".
    #[tokio::test]
    async fn in_process_calls_share_the_local_clients_cap() {
        let s = BridgeService::with_limits(SimLimits {
            max_worlds_per_client: 2,
            ..SimLimits::default()
        });
        create(&s).await;
        create(&s).await;
        let e = s.create_world(Request::new(one_disk())).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::ResourceExhausted);
        assert!(e.message().starts_with("client local"), "{}", e.message());
        assert_eq!(s.live_worlds(), 2, "a refused world is never built");
    }

    #[test]
    fn a_deadline_counts_from_the_calls_arrival_less_the_margin() {
        let mut r = Request::new(());
        let arrived = Instant::now() - Duration::from_millis(40);
        r.extensions_mut().insert(Arrival(arrived));
        r.metadata_mut()
            .insert("grpc-timeout", "100m".parse().unwrap());
        let at = deadline(&r).unwrap();
        assert_eq!(at, arrived + Duration::from_millis(100) - DEADLINE_MARGIN);
        r.metadata_mut()
            .insert("grpc-timeout", "1u".parse().unwrap());
        assert_eq!(deadline(&r).unwrap(), arrived, "never before the arrival");
        assert_eq!(deadline(&Request::new(())), None);
    }
}
