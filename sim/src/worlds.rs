//! The bridge's table of live worlds: ids with 128 random bits, admission by count (the
//! server's and each client's) and by size (objects over all live worlds, since a world's
//! memory grows with its objects), and expiry of worlds idle for longer than the TTL.
//!
//! A world is dropped — its memory handed back to the allocator — once it is out of the table
//! and no call holds it: closing or expiring removes it from the table, and the sweep never
//! expires a world a call is using.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use rand::Rng;
use taskspace_physics::World;
use taskspace_proto::sim::SimRequestError;

/// Ids of expired worlds remembered, to answer "expired" rather than "unknown" (≈ 40 bytes
/// each); older ones are forgotten and answer "unknown".
const TOMBSTONES: usize = 4096;

/// What the table admits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableLimits {
    /// Worlds held at once over all clients.
    pub max_worlds: usize,
    /// Worlds one client (one IP address) holds at once.
    pub max_worlds_per_client: usize,
    /// Objects over all live worlds.
    pub max_world_objects: usize,
    /// Idle time after which a world is removed; `None`: never.
    pub ttl: Option<Duration>,
}

impl TableLimits {
    /// The TTL in seconds as error messages quote it (0: never).
    fn ttl_s(&self) -> f64 {
        self.ttl.map_or(0.0, |t| t.as_secs_f64())
    }
}

/// Worlds created, closed and expired since the table was made (the operators' counters).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WorldTally {
    /// Worlds put in the table.
    pub created: u64,
    /// Worlds removed by a close.
    pub closed: u64,
    /// Worlds removed after the idle TTL.
    pub expired: u64,
}

/// The counters of [`WorldTally`], added to under the table's lock and read without it.
#[derive(Debug, Default)]
struct Counts {
    created: AtomicU64,
    closed: AtomicU64,
    expired: AtomicU64,
}

/// Counts the worlds alive (in the table, or out of it but still held by a call).
#[derive(Debug)]
struct LiveGuard(Arc<AtomicUsize>);

impl LiveGuard {
    fn new(live: &Arc<AtomicUsize>) -> Self {
        live.fetch_add(1, Ordering::Relaxed);
        LiveGuard(live.clone())
    }
}

impl Drop for LiveGuard {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// One live world and when a call last used it.
#[derive(Debug)]
pub struct Slot {
    world: Mutex<World>,
    last_used: Mutex<Instant>,
    _live: LiveGuard,
}

impl Slot {
    fn touch(&self) {
        if let Ok(mut t) = self.last_used.lock() {
            *t = Instant::now();
        }
    }

    fn idle(&self, now: Instant) -> Duration {
        self.last_used
            .lock()
            .map_or(Duration::ZERO, |t| now.saturating_duration_since(*t))
    }
}

/// A call's hold on a world: the world is not expired while held, and its idle time restarts
/// when the hold ends.
#[derive(Debug)]
pub struct Lease(Arc<Slot>);

impl Lease {
    /// The world, behind its own mutex (pushes in one world run one at a time).
    pub fn world(&self) -> &Mutex<World> {
        &self.0.world
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        self.0.touch();
    }
}

#[derive(Debug)]
struct Entry {
    slot: Arc<Slot>,
    client: String,
    objects: usize,
}

#[derive(Debug, Default)]
struct Inner {
    worlds: HashMap<String, Entry>,
    /// Worlds in the table and being created (reserved).
    held: usize,
    /// The same, per client.
    per_client: HashMap<String, usize>,
    /// Objects of the worlds in the table and being created.
    objects: usize,
    expired: VecDeque<String>,
    expired_set: HashSet<String>,
    counts: Arc<Counts>,
}

impl Inner {
    fn release(&mut self, client: &str, objects: usize) {
        self.held = self.held.saturating_sub(1);
        self.objects = self.objects.saturating_sub(objects);
        if let Some(n) = self.per_client.get_mut(client) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                self.per_client.remove(client);
            }
        }
    }

    /// Takes `id` out of the table; the caller drops the slot after unlocking.
    fn take(&mut self, id: &str) -> Option<Arc<Slot>> {
        let e = self.worlds.remove(id)?;
        self.release(&e.client, e.objects);
        Some(e.slot)
    }

    /// Remembers `id` as expired (and counts it).
    fn bury(&mut self, id: String) {
        self.counts.expired.fetch_add(1, Ordering::Relaxed);
        if self.expired.len() >= TOMBSTONES
            && let Some(old) = self.expired.pop_front()
        {
            self.expired_set.remove(&old);
        }
        self.expired_set.insert(id.clone());
        self.expired.push_back(id);
    }

    /// Removes the worlds idle for longer than `ttl` that no call holds.
    fn sweep(&mut self, ttl: Duration, now: Instant) -> Vec<Arc<Slot>> {
        let stale: Vec<String> = self
            .worlds
            .iter()
            .filter(|(_, e)| Arc::strong_count(&e.slot) == 1 && e.slot.idle(now) > ttl)
            .map(|(id, _)| id.clone())
            .collect();
        let mut gone = Vec::with_capacity(stale.len());
        for id in stale {
            gone.extend(self.take(&id));
            self.bury(id);
        }
        gone
    }
}

/// The live worlds by id, with their admission and expiry.
#[derive(Debug)]
pub struct WorldTable {
    inner: Mutex<Inner>,
    limits: TableLimits,
    live: Arc<AtomicUsize>,
    counts: Arc<Counts>,
}

/// Room for one world being created: counted against every limit until inserted or dropped.
#[derive(Debug)]
pub struct Reservation<'a> {
    table: &'a WorldTable,
    client: String,
    objects: usize,
    inserted: bool,
}

impl Reservation<'_> {
    /// Puts the built world in the table under a new id (`world-` and 32 hex digits: 128
    /// random bits from the thread's CSPRNG, so no client can guess another's).
    pub fn insert(mut self, world: World) -> Result<String, SimRequestError> {
        let slot = Arc::new(Slot {
            world: Mutex::new(world),
            last_used: Mutex::new(Instant::now()),
            _live: LiveGuard::new(&self.table.live),
        });
        let mut inner = self.table.lock()?;
        let id = loop {
            let id = format!("world-{:032x}", rand::rng().random::<u128>());
            if !inner.worlds.contains_key(&id) {
                break id;
            }
        };
        let entry = Entry {
            slot,
            client: self.client.clone(),
            objects: self.objects,
        };
        inner.worlds.insert(id.clone(), entry);
        inner.counts.created.fetch_add(1, Ordering::Relaxed);
        self.inserted = true;
        Ok(id)
    }
}

impl Drop for Reservation<'_> {
    fn drop(&mut self) {
        if !self.inserted
            && let Ok(mut inner) = self.table.inner.lock()
        {
            inner.release(&self.client, self.objects);
        }
    }
}

impl WorldTable {
    /// An empty table under `limits` (each limit at least 1).
    pub fn new(limits: TableLimits) -> Self {
        let limits = TableLimits {
            max_worlds: limits.max_worlds.max(1),
            max_worlds_per_client: limits.max_worlds_per_client.max(1),
            max_world_objects: limits.max_world_objects.max(1),
            ttl: limits.ttl.filter(|t| !t.is_zero()),
        };
        let counts = Arc::new(Counts::default());
        WorldTable {
            inner: Mutex::new(Inner {
                counts: counts.clone(),
                ..Inner::default()
            }),
            limits,
            live: Arc::new(AtomicUsize::new(0)),
            counts,
        }
    }

    /// The limits in force.
    pub fn limits(&self) -> &TableLimits {
        &self.limits
    }

    /// Worlds alive: in the table, or closed or expired but still held by a call finishing.
    pub fn live(&self) -> usize {
        self.live.load(Ordering::Relaxed)
    }

    /// Worlds created, closed and expired so far (read without the table's lock).
    pub fn tally(&self) -> WorldTally {
        WorldTally {
            created: self.counts.created.load(Ordering::Relaxed),
            closed: self.counts.closed.load(Ordering::Relaxed),
            expired: self.counts.expired.load(Ordering::Relaxed),
        }
    }

    fn lock(&self) -> Result<MutexGuard<'_, Inner>, SimRequestError> {
        self.inner
            .lock()
            .map_err(|_| SimRequestError::Internal("world table poisoned".into()))
    }

    /// Room for a world of `objects` objects for `client`, after removing expired worlds;
    /// RESOURCE_EXHAUSTED naming the limit that refuses it.
    pub fn reserve(
        &self,
        client: &str,
        objects: usize,
    ) -> Result<Reservation<'_>, SimRequestError> {
        let l = self.limits;
        let mut inner = self.lock()?;
        let gone = l.ttl.map(|t| inner.sweep(t, Instant::now()));
        if inner.held >= l.max_worlds {
            return Err(SimRequestError::TooManyWorlds(l.max_worlds));
        }
        if inner.per_client.get(client).copied().unwrap_or(0) >= l.max_worlds_per_client {
            return Err(SimRequestError::TooManyClientWorlds {
                client: client.to_string(),
                cap: l.max_worlds_per_client,
                ttl_s: l.ttl_s(),
            });
        }
        if inner.objects + objects > l.max_world_objects {
            return Err(SimRequestError::ObjectBudget {
                budget: l.max_world_objects,
                used: inner.objects,
                asked: objects,
            });
        }
        inner.held += 1;
        inner.objects += objects;
        *inner.per_client.entry(client.to_string()).or_default() += 1;
        drop(inner);
        drop(gone);
        Ok(Reservation {
            table: self,
            client: client.to_string(),
            objects,
            inserted: false,
        })
    }

    /// The world `id`, held for one call (its idle time restarts); NOT_FOUND if unknown or
    /// expired (a world idle beyond the TTL expires here even before the sweep removes it).
    pub fn get(&self, id: &str) -> Result<Lease, SimRequestError> {
        let mut inner = self.lock()?;
        let Some(e) = inner.worlds.get(id) else {
            return Err(self.missing(&inner, id));
        };
        let idle = e.slot.idle(Instant::now());
        let in_use = Arc::strong_count(&e.slot) > 1;
        let lease = Lease(e.slot.clone());
        if self.limits.ttl.is_some_and(|t| idle > t && !in_use) {
            drop(lease);
            let gone = inner.take(id);
            inner.bury(id.to_string());
            drop(inner);
            drop(gone);
            return Err(self.expired(id));
        }
        lease.0.touch();
        Ok(lease)
    }

    /// Removes the world `id` (dropped once no call holds it); NOT_FOUND if unknown or
    /// expired.
    pub fn remove(&self, id: &str) -> Result<(), SimRequestError> {
        let mut inner = self.lock()?;
        match inner.take(id) {
            Some(slot) => {
                inner.counts.closed.fetch_add(1, Ordering::Relaxed);
                drop(inner);
                drop(slot);
                Ok(())
            }
            None => Err(self.missing(&inner, id)),
        }
    }

    /// Removes every world idle beyond the TTL that no call holds; how many it removed.
    pub fn sweep(&self) -> usize {
        let Some(ttl) = self.limits.ttl else {
            return 0;
        };
        let Ok(mut inner) = self.inner.lock() else {
            return 0;
        };
        let gone = inner.sweep(ttl, Instant::now());
        drop(inner);
        gone.len()
    }

    fn missing(&self, inner: &Inner, id: &str) -> SimRequestError {
        if inner.expired_set.contains(id) {
            self.expired(id)
        } else {
            SimRequestError::UnknownWorld(id.to_string())
        }
    }

    fn expired(&self, id: &str) -> SimRequestError {
        SimRequestError::ExpiredWorld {
            id: id.to_string(),
            ttl_s: self.limits.ttl_s(),
        }
    }
}
