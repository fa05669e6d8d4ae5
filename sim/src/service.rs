//! The `taskspace.v1.Bridge` service: handlers validate and convert (through
//! `taskspace_proto::sim`), run the physics on a blocking thread under the world's own mutex,
//! and respond. Worlds are independent: pushes in different worlds run in parallel.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use taskspace_physics::{StepBound, World};
use taskspace_proto::deadline::request_timeout;
use taskspace_proto::error::clip as conv_clip;
use taskspace_proto::sim::{
    self as conv, ApplyPrimitive, ApplyTipPath, CreateWorld, ResetWorld, SimRequestError,
};
use taskspace_proto::v1;
use tonic::{Request, Response, Status};
use tracing::{Instrument, debug, info, info_span};

/// Most worlds one server holds at once, unless configured otherwise.
pub const DEFAULT_MAX_WORLDS: usize = 256;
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
        }
    }
}

type SharedWorld = Arc<Mutex<World>>;

/// The Bridge service: a set of worlds by id.
#[derive(Debug)]
pub struct BridgeService {
    worlds: Mutex<HashMap<String, SharedWorld>>,
    next_id: AtomicU64,
    max_worlds: usize,
    limits: SimLimits,
    shutdown: Arc<AtomicBool>,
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
            worlds: Mutex::new(HashMap::new()),
            next_id: AtomicU64::new(1),
            max_worlds: limits.max_worlds.max(1),
            limits,
            shutdown: Arc::new(AtomicBool::new(false)),
        }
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
        let max = self.limits.max_objects;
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
            deadline: request_timeout(request).map(|d| Instant::now() + d),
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

    fn world(&self, id: &str) -> Result<SharedWorld, SimRequestError> {
        let id = conv::world_id(id)?;
        self.worlds
            .lock()
            .map_err(|_| SimRequestError::Internal("world table poisoned".into()))?
            .get(&id)
            .cloned()
            .ok_or(SimRequestError::UnknownWorld(id))
    }
}

/// Runs `f` on the world on a blocking thread.
async fn with_world<T: Send + 'static>(
    world: SharedWorld,
    f: impl FnOnce(&mut World) -> Result<T, SimRequestError> + Send + 'static,
) -> Result<T, SimRequestError> {
    let span = tracing::Span::current();
    tokio::task::spawn_blocking(move || {
        let _entered = span.enter();
        let mut w = world
            .lock()
            .map_err(|_| SimRequestError::Internal("a push in this world panicked".into()))?;
        f(&mut w)
    })
    .await
    .map_err(|e| SimRequestError::Internal(format!("physics worker failed: {e}")))?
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
        let msg = request.into_inner();
        let span = info_span!(
            "create_world",
            objects = msg.scene.as_ref().map_or(0, |s| s.objects.len()),
            world_id = tracing::field::Empty
        );
        async move {
            self.check_size(msg.scene.as_ref())?;
            let CreateWorld { scene, settings } = CreateWorld::try_from(&msg)?;
            self.check_push_time(&settings)?;
            if self.worlds.lock().map_or(0, |w| w.len()) >= self.max_worlds {
                return Err(SimRequestError::TooManyWorlds(self.max_worlds));
            }
            let _cancel = cancel;
            let (world, observation) = tokio::task::spawn_blocking(move || {
                World::new_within(scene, settings, &bound).map(|mut w| {
                    let o = w.observe();
                    (w, o)
                })
            })
            .await
            .map_err(|e| SimRequestError::Internal(format!("physics worker failed: {e}")))??;
            let id = format!("world-{}", self.next_id.fetch_add(1, Ordering::Relaxed));
            {
                let mut worlds = self
                    .worlds
                    .lock()
                    .map_err(|_| SimRequestError::Internal("world table poisoned".into()))?;
                if worlds.len() >= self.max_worlds {
                    return Err(SimRequestError::TooManyWorlds(self.max_worlds));
                }
                worlds.insert(id.clone(), Arc::new(Mutex::new(world)));
            }
            tracing::Span::current().record("world_id", id.as_str());
            info!("created");
            Ok(Response::new(v1::CreateWorldResponse {
                world_id: id,
                observation: Some(conv::observation_to(&observation)),
            }))
        }
        .instrument(span)
        .await
        .map_err(|e: SimRequestError| Status::from(e))
    }

    async fn reset_world(
        &self,
        request: Request<v1::ResetWorldRequest>,
    ) -> Result<Response<v1::Observation>, Status> {
        let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
        let bound = self.bound(&request, &cancel);
        let msg = request.into_inner();
        let span = info_span!("reset_world", world_id = %conv_clip(&msg.world_id));
        async move {
            let _cancel = cancel;
            self.check_size(msg.scene.as_ref())?;
            let ResetWorld {
                world_id,
                scene,
                seed,
            } = ResetWorld::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let o = with_world(world, move |w| {
                w.reset_within(scene, seed, &bound)?;
                Ok(w.observe())
            })
            .await?;
            Ok(Response::new(conv::observation_to(&o)))
        }
        .instrument(span)
        .await
        .map_err(|e: SimRequestError| Status::from(e))
    }

    async fn observe(
        &self,
        request: Request<v1::ObserveRequest>,
    ) -> Result<Response<v1::Observation>, Status> {
        let v1::ObserveRequest { world_id } = request.into_inner();
        let span = info_span!("observe", world_id = %conv_clip(&world_id));
        async move {
            let world = self.world(&world_id)?;
            let o = with_world(world, |w| Ok(w.observe())).await?;
            Ok(Response::new(conv::observation_to(&o)))
        }
        .instrument(span)
        .await
        .map_err(|e: SimRequestError| Status::from(e))
    }

    async fn apply_primitive(
        &self,
        request: Request<v1::ApplyPrimitiveRequest>,
    ) -> Result<Response<v1::PushOutcome>, Status> {
        let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
        let bound = self.bound(&request, &cancel);
        let msg = request.into_inner();
        let span = info_span!(
            "apply_primitive",
            world_id = %conv_clip(&msg.world_id),
            object_id = %conv_clip(&msg.object_id),
            primitive = msg.primitive
        );
        async move {
            let ApplyPrimitive {
                world_id,
                object_id,
                primitive,
                distance,
            } = ApplyPrimitive::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let out = with_world(world, move |w| {
                Ok(w.apply_primitive_within(&object_id, primitive, distance, &bound)?)
            })
            .await?;
            drop(cancel);
            debug!(cpu_ms = out.cpu_s * 1e3, "pushed");
            Ok(Response::new(conv::outcome_to(&out)))
        }
        .instrument(span)
        .await
        .map_err(|e: SimRequestError| Status::from(e))
    }

    async fn apply_tip_path(
        &self,
        request: Request<v1::ApplyTipPathRequest>,
    ) -> Result<Response<v1::PushOutcome>, Status> {
        let cancel = CancelOnDrop(Arc::new(AtomicBool::new(false)));
        let bound = self.bound(&request, &cancel);
        let msg = request.into_inner();
        let span = info_span!(
            "apply_tip_path",
            world_id = %conv_clip(&msg.world_id),
            waypoints = msg.waypoints.len()
        );
        async move {
            self.check_waypoints(msg.waypoints.len())?;
            let ApplyTipPath {
                world_id,
                path,
                object_id,
            } = ApplyTipPath::try_from(&msg)?;
            let world = self.world(&world_id)?;
            let out = with_world(world, move |w| {
                Ok(w.apply_tip_path_within(&path, object_id.as_deref(), &bound)?)
            })
            .await?;
            drop(cancel);
            debug!(cpu_ms = out.cpu_s * 1e3, "pushed");
            Ok(Response::new(conv::outcome_to(&out)))
        }
        .instrument(span)
        .await
        .map_err(|e: SimRequestError| Status::from(e))
    }

    async fn close_world(
        &self,
        request: Request<v1::CloseWorldRequest>,
    ) -> Result<Response<v1::CloseWorldResponse>, Status> {
        let v1::CloseWorldRequest { world_id } = request.into_inner();
        let span = info_span!("close_world", world_id = %conv_clip(&world_id));
        async move {
            let id = conv::world_id(&world_id)?;
            let removed = self
                .worlds
                .lock()
                .map_err(|_| SimRequestError::Internal("world table poisoned".into()))?
                .remove(&id);
            match removed {
                Some(_) => {
                    info!("closed");
                    Ok(Response::new(v1::CloseWorldResponse {}))
                }
                None => Err(SimRequestError::UnknownWorld(id)),
            }
        }
        .instrument(span)
        .await
        .map_err(|e: SimRequestError| Status::from(e))
    }
}
