//! The replicas of one service that a client knows of, and which of them takes the next call:
//! the less loaded of two chosen at random (the "power of two choices"), load being the calls
//! in flight on each — a plan's stream counts until it ends, so a replica busy with long plans
//! is passed over for an idle one. A replica whose connection just failed is skipped for
//! [`DOWN_FOR`], so a retry lands on another; the set itself follows DNS ([`Replicas::update`]).

use rand::Rng;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError, RwLock};
use std::time::{Duration, Instant};
use tonic::transport::{Channel, Endpoint};

/// How long a replica whose connection failed is passed over while others are up.
pub const DOWN_FOR: Duration = Duration::from_secs(3);

/// One replica: its connection and how busy it is.
#[derive(Debug)]
struct Member {
    /// Its URL (`http://10.0.1.7:50051`): the key the set is ordered and updated by.
    key: String,
    channel: Channel,
    in_flight: AtomicUsize,
    served: AtomicU64,
    down_until: Mutex<Option<Instant>>,
}

impl Member {
    fn new(key: String, channel: Channel) -> Arc<Member> {
        Arc::new(Member {
            key,
            channel,
            in_flight: AtomicUsize::new(0),
            served: AtomicU64::new(0),
            down_until: Mutex::new(None),
        })
    }

    fn down_until(&self) -> Option<Instant> {
        *self
            .down_until
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    fn up(&self, now: Instant) -> bool {
        self.down_until().is_none_or(|t| t <= now)
    }
}

/// The replica set of one service. Shared by every clone of the client's connection.
#[derive(Debug)]
pub struct Replicas {
    members: RwLock<Vec<Arc<Member>>>,
    /// Counts the updates that changed the set.
    generation: tokio::sync::watch::Sender<u64>,
}

impl Default for Replicas {
    fn default() -> Self {
        Replicas {
            members: RwLock::default(),
            generation: tokio::sync::watch::Sender::new(0),
        }
    }
}

/// A call's hold on the replica that took it: counted in its load until dropped (a stream's
/// lease lives as long as its body).
#[derive(Debug)]
pub struct Lease(Arc<Member>);

impl Lease {
    /// The replica's connection.
    pub fn channel(&self) -> Channel {
        self.0.channel.clone()
    }

    /// The replica's URL.
    pub fn key(&self) -> &str {
        &self.0.key
    }

    /// The replica failed this call in its transport (refused, reset, going away): pass it over
    /// for [`DOWN_FOR`].
    pub fn fail(&self) {
        let mut down = self
            .0
            .down_until
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        *down = Some(Instant::now() + DOWN_FOR);
        tracing::debug!(replica = %self.0.key, "replica passed over after a failure");
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::Relaxed);
    }
}

/// What a client has sent to one replica so far.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Served {
    /// The replica's URL.
    pub key: String,
    /// Calls it has taken.
    pub calls: u64,
}

impl Replicas {
    /// A set of `members` (URL and connection).
    pub fn of(members: Vec<(String, Channel)>) -> Arc<Replicas> {
        let set = Arc::new(Replicas::default());
        let mut all: Vec<Arc<Member>> = members
            .into_iter()
            .map(|(k, c)| Member::new(k, c))
            .collect();
        all.sort_by(|a, b| a.key.cmp(&b.key));
        *set.write() = all;
        set
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, Vec<Arc<Member>>> {
        self.members.read().unwrap_or_else(PoisonError::into_inner)
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, Vec<Arc<Member>>> {
        self.members.write().unwrap_or_else(PoisonError::into_inner)
    }

    /// Makes the set exactly `members` (URL and endpoint): a URL already known keeps its
    /// connection and load, a new one is connected lazily, one no longer listed leaves (its
    /// streams in flight go on). Returns whether anything changed.
    pub fn update(&self, members: Vec<(String, Endpoint)>) -> bool {
        let mut all = self.write();
        let before: Vec<String> = all.iter().map(|m| m.key.clone()).collect();
        let mut next: Vec<Arc<Member>> = members
            .into_iter()
            .map(|(key, endpoint)| match all.iter().find(|m| m.key == key) {
                Some(m) => m.clone(),
                None => Member::new(key, endpoint.connect_lazy()),
            })
            .collect();
        next.sort_by(|a, b| a.key.cmp(&b.key));
        next.dedup_by(|a, b| a.key == b.key);
        let changed = next.iter().map(|m| &m.key).ne(before.iter());
        *all = next;
        if changed {
            self.generation.send_modify(|g| *g += 1);
        }
        changed
    }

    /// Wakes on each update that changes the set (`changed().await` on the receiver).
    pub fn watch(&self) -> tokio::sync::watch::Receiver<u64> {
        self.generation.subscribe()
    }

    /// The replicas' URLs, in order.
    pub fn keys(&self) -> Vec<String> {
        self.read().iter().map(|m| m.key.clone()).collect()
    }

    /// How many calls each replica has taken from this client.
    pub fn served(&self) -> Vec<Served> {
        self.read()
            .iter()
            .map(|m| Served {
                key: m.key.clone(),
                calls: m.served.load(Ordering::Relaxed),
            })
            .collect()
    }

    /// The replica for the next call, leased: with `spread = Some(i)` the `i`-th of the
    /// replicas that are up (modulo their number, in URL order), else the less loaded of two
    /// drawn at random among them. When none is up, the one that failed longest ago. `None`
    /// for an empty set.
    pub fn pick(&self, spread: Option<usize>) -> Option<Lease> {
        let all = self.read();
        let now = Instant::now();
        let up: Vec<&Arc<Member>> = all.iter().filter(|m| m.up(now)).collect();
        let chosen = match (spread, up.len()) {
            (_, 0) => all.iter().min_by_key(|m| m.down_until())?,
            (Some(i), n) => up[i % n],
            (None, 1) => up[0],
            (None, n) => {
                let mut rng = rand::rng();
                let a = rng.random_range(0..n);
                let b = (a + rng.random_range(1..n)) % n;
                let load = |m: &Member| m.in_flight.load(Ordering::Relaxed);
                if load(up[b]) < load(up[a]) {
                    up[b]
                } else {
                    up[a]
                }
            }
        };
        chosen.in_flight.fetch_add(1, Ordering::Relaxed);
        chosen.served.fetch_add(1, Ordering::Relaxed);
        Some(Lease(chosen.clone()))
    }
}

/// The URL of a resolved replica: `scheme://ADDR`.
pub fn url_of(scheme: &str, addr: SocketAddr) -> String {
    format!("{scheme}://{addr}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(n: usize) -> Arc<Replicas> {
        Replicas::of(
            (0..n)
                .map(|i| {
                    let url = format!("http://127.0.0.1:{}", 1000 + i);
                    let ch = Endpoint::from_shared(url.clone()).unwrap().connect_lazy();
                    (url, ch)
                })
                .collect(),
        )
    }

    #[tokio::test]
    async fn held_leases_spread_calls_evenly() {
        let r = set(3);
        // 60 calls that all stay open: each goes to the less loaded of two, so no replica can
        // get ahead of another by more than one or two.
        let leases: Vec<Lease> = (0..60).map(|_| r.pick(None).unwrap()).collect();
        let calls: Vec<u64> = r.served().iter().map(|s| s.calls).collect();
        assert!(calls.iter().all(|&c| (18..=22).contains(&c)), "{calls:?}");
        drop(leases);
        assert!(
            r.read()
                .iter()
                .all(|m| m.in_flight.load(Ordering::Relaxed) == 0)
        );
    }

    #[tokio::test]
    async fn a_failed_replica_is_passed_over_while_others_are_up() {
        let r = set(3);
        let first = r.pick(Some(0)).unwrap();
        let failed = first.key().to_string();
        first.fail();
        drop(first);
        for _ in 0..50 {
            assert_ne!(r.pick(None).unwrap().key(), failed);
        }
        // With every replica down, a call still goes somewhere: the one that failed first.
        for i in 0..3 {
            r.pick(Some(i)).unwrap().fail();
        }
        assert!(r.pick(None).is_some());
    }

    #[tokio::test]
    async fn spread_members_land_on_distinct_replicas() {
        let r = set(3);
        let keys: Vec<String> = (0..3)
            .map(|i| r.pick(Some(i)).unwrap().key().to_string())
            .collect();
        assert_eq!(keys, r.keys());
        assert_eq!(r.pick(Some(4)).unwrap().key(), r.keys()[1]);
    }

    #[tokio::test]
    async fn an_update_keeps_known_replicas_and_their_load() {
        let r = set(2);
        let held = r.pick(Some(1)).unwrap();
        let kept = held.key().to_string();
        let endpoint = |u: &str| (u.to_string(), Endpoint::from_shared(u.to_string()).unwrap());
        assert!(r.update(vec![endpoint(&kept), endpoint("http://127.0.0.1:2000")]));
        assert_eq!(r.keys(), vec![kept.clone(), "http://127.0.0.1:2000".into()]);
        let m = r.read().iter().find(|m| m.key == kept).cloned().unwrap();
        assert_eq!(
            m.in_flight.load(Ordering::Relaxed),
            1,
            "its stream still counts"
        );
        assert!(!r.update(vec![endpoint("http://127.0.0.1:2000"), endpoint(&kept)]));
        assert!(r.update(vec![]));
        assert!(r.pick(None).is_none());
        drop(held);
    }
}
