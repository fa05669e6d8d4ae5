//! Replicas: a `dns:///` target followed as replicas come and go, plans balanced per call by
//! load, failover when a replica dies mid-stream, and portfolio queries (merged, spread over
//! distinct replicas, stopped at the target, going on without a dead member).

use crate::proxy::{Proxy, proxy};
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use taskspace_client::plan::{ClientSecurity, stream_finished};
use taskspace_client::portfolio::stream_portfolio;
use taskspace_client::transport::{self, Replicas, Resolve};
use taskspace_proto::v1;
use taskspace_proto::v1::planner_client::PlannerClient;
use taskspace_server::{Limits, PlannerService, Security};
use taskspace_tests::{Server, plan_request, start_planner_with, within};

/// A resolver whose answer the test sets.
#[derive(Default)]
struct Table(Mutex<Vec<SocketAddr>>);

impl Table {
    fn set(&self, servers: &[&str]) {
        *self.0.lock().unwrap() = servers.iter().map(|s| addr(s)).collect();
    }
}

impl Resolve for Table {
    fn resolve(
        &self,
        _host: &str,
        _port: u16,
    ) -> Pin<Box<dyn Future<Output = std::io::Result<Vec<SocketAddr>>> + Send + '_>> {
        let addrs = self.0.lock().unwrap().clone();
        Box::pin(async move { Ok(addrs) })
    }
}

fn addr(url: &str) -> SocketAddr {
    url.trim_start_matches("http://").parse().unwrap()
}

/// `n` planners with room for 64 jobs each, and their services (to count what each served).
async fn planners(n: usize) -> (Vec<Server>, Vec<PlannerService>) {
    let mut servers = Vec::new();
    let mut services = Vec::new();
    for _ in 0..n {
        let s = PlannerService::new(Limits {
            max_jobs: 64,
            max_workers: 1,
            ..Limits::default()
        });
        servers.push(start_planner_with(s.clone(), Security::default()).await);
        services.push(s);
    }
    (servers, services)
}

fn client_over(replicas: Arc<Replicas>) -> PlannerClient<transport::Conn> {
    PlannerClient::new(transport::conn_over(replicas, &ClientSecurity::default()).unwrap())
}

async fn dns(table: Arc<Table>) -> Arc<Replicas> {
    transport::replicas_resolving(
        "dns:///planners.test:50051",
        &ClientSecurity::default(),
        table,
    )
    .await
    .unwrap()
}

/// The replica set of a URL or comma-separated list (no DNS).
async fn fixed(urls: &str) -> Arc<Replicas> {
    transport::replicas_resolving(urls, &ClientSecurity::default(), Arc::new(Table::default()))
        .await
        .unwrap()
}

fn tset3(budget_ms: u64, seed: u64) -> v1::PlanRequest {
    plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms,
            seed,
            workers: 1,
            ..Default::default()
        },
    )
}

fn served(services: &[PlannerService]) -> Vec<u64> {
    services.iter().map(|s| s.plan_requests()).collect()
}

/// Returns once the services have received `n` plan requests between them: woken by
/// whichever of them receives the next one.
async fn until_served(services: &[PlannerService], n: u64) {
    loop {
        let seen = served(services);
        if seen.iter().sum::<u64>() >= n {
            return;
        }
        let mut next = tokio::task::JoinSet::new();
        for (s, k) in services.iter().zip(seen) {
            let s = s.clone();
            next.spawn(async move { s.wait_until(|s| s.plan_requests() > k).await });
        }
        next.join_next().await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dns_target_follows_replicas_as_they_come_and_go() {
    let (servers, services) = planners(3).await;
    let table = Arc::new(Table::default());
    table.set(&[&servers[0].url, &servers[1].url]);
    let replicas = dns(table.clone()).await;
    let mut client = client_over(replicas.clone());
    for seed in 0..12 {
        stream_finished(&mut client, tset3(5, seed), None)
            .await
            .unwrap();
    }
    let before = served(&services);
    assert_eq!(before[2], 0, "not resolved yet: {before:?}");
    assert!(before[0] > 0 && before[1] > 0, "{before:?}");
    // The first replica goes, the third comes: the next resolution follows.
    let mut changes = replicas.watch();
    table.set(&[&servers[1].url, &servers[2].url]);
    tokio::time::timeout(Duration::from_secs(10), changes.changed())
        .await
        .expect("re-resolved within 10 s")
        .unwrap();
    for seed in 0..12 {
        stream_finished(&mut client, tset3(5, seed), None)
            .await
            .unwrap();
    }
    let after = served(&services);
    assert_eq!(
        after[0], before[0],
        "a replica no longer resolved gets nothing"
    );
    assert!(after[2] > 0 && after[1] > before[1], "{after:?}");
}

#[tokio::test]
async fn a_dns_name_that_resolves_to_nothing_is_an_error() {
    let table = Arc::new(Table::default());
    let e = transport::replicas_resolving(
        "dns:///planners.test:50051",
        &ClientSecurity::default(),
        table,
    )
    .await
    .expect_err("no address");
    assert!(format!("{e:#}").contains("resolves to no address"), "{e:#}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_plans_are_balanced_by_load_over_the_replicas() {
    let (servers, services) = planners(3).await;
    let table = Arc::new(Table::default());
    table.set(&[&servers[0].url, &servers[1].url, &servers[2].url]);
    let client = client_over(dns(table).await);
    let mut tasks = tokio::task::JoinSet::new();
    for seed in 0..48 {
        let mut c = client.clone();
        tasks.spawn(async move { stream_finished(&mut c, tset3(300, seed), None).await });
    }
    while let Some(r) = tasks.join_next().await {
        r.unwrap().unwrap();
    }
    // Each call goes to the less busy of two: with every stream open at once, the shares
    // cannot drift far from a third (random choice would leave 11..21 with 95 % odds).
    let n = served(&services);
    assert_eq!(n.iter().sum::<u64>(), 48);
    assert!(n.iter().all(|&k| (13..=19).contains(&k)), "{n:?}");
}

/// Three planners, the first behind a proxy that can be cut.
async fn three_with_a_fragile_one() -> (Vec<Server>, Vec<PlannerService>, Proxy, Vec<String>) {
    let (servers, services) = planners(3).await;
    let p = proxy(servers[0].url.trim_start_matches("http://").to_string()).await;
    let urls = vec![
        p.url.clone(),
        servers[1].url.clone(),
        servers[2].url.clone(),
    ];
    (servers, services, p, urls)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plans_on_a_replica_that_dies_go_on_on_the_others() {
    let (_servers, services, p, urls) = three_with_a_fragile_one().await;
    let replicas = fixed(&urls.join(",")).await;
    let client = client_over(replicas.clone());
    let mut tasks = tokio::task::JoinSet::new();
    for seed in 0..9 {
        let mut c = client.clone();
        tasks.spawn(async move { stream_finished(&mut c, tset3(1200, seed), None).await });
    }
    // Once every plan is under way, the proxied replica dies for good.
    within(20, "every plan arrives", until_served(&services, 9)).await;
    let on_fragile = services[0].plan_requests();
    assert!(on_fragile > 0, "{:?}", served(&services));
    p.crash();
    let mut ok = 0;
    while let Some(r) = tasks.join_next().await {
        let s = r
            .unwrap()
            .expect("a plan whose replica died goes on on another");
        assert!(s.finished.plan.is_some());
        ok += 1;
    }
    assert_eq!(ok, 9);
    let n = served(&services);
    // The plans the dead replica had were each sent again to a live one.
    assert_eq!(n[1] + n[2], 9, "{n:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_portfolio_puts_its_members_on_distinct_replicas_and_keeps_the_best() {
    let (servers, services) = planners(3).await;
    let urls: Vec<String> = servers.iter().map(|s| s.url.clone()).collect();
    let replicas = fixed(&urls.join(",")).await;
    let client = client_over(replicas);
    let p = stream_portfolio(&client, tset3(300, 10), 3, None)
        .await
        .unwrap();
    assert_eq!(
        served(&services),
        vec![1, 1, 1],
        "one member on each replica"
    );
    let seeds: Vec<u64> = p.members.iter().map(|m| m.seed).collect();
    assert_eq!(seeds, vec![10, 11, 12]);
    let best = p
        .members
        .iter()
        .filter_map(|m| m.cost)
        .fold(f64::INFINITY, f64::min);
    let merged = p.streamed.finished.plan.as_ref().unwrap().cost;
    assert!(
        merged <= best + 1e-12,
        "merged {merged} against best member {best}"
    );
    // The merged anytime stream only ever improves.
    let costs: Vec<f64> = p.streamed.improvements.iter().map(|i| i.1).collect();
    assert!(costs.windows(2).all(|w| w[1] < w[0]), "{costs:?}");
    assert_eq!(
        p.streamed.finished.nodes,
        p.members.iter().map(|m| m.nodes).sum::<u64>()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_portfolio_stops_every_member_once_one_reaches_the_target() {
    let (servers, services) = planners(3).await;
    let urls: Vec<String> = servers.iter().map(|s| s.url.clone()).collect();
    let replicas = fixed(&urls.join(",")).await;
    let client = client_over(replicas);
    // A target any member reaches at once, on a budget none would end by itself.
    let mut r = tset3(30_000, 1);
    let first = taskspace_tests::plan_to_end(
        &mut PlannerClient::new(
            tonic::transport::Channel::from_shared(servers[0].url.clone())
                .unwrap()
                .connect()
                .await
                .unwrap(),
        ),
        tset3(50, 1),
    )
    .await
    .unwrap();
    r.options.as_mut().unwrap().target_cost = Some(first.initial_cost - 1e-6);
    let p = tokio::time::timeout(
        Duration::from_secs(20),
        stream_portfolio(&client, r, 3, None),
    )
    .await
    .expect("the portfolio ends at its target, long before the budget")
    .unwrap();
    assert_eq!(
        p.streamed.finished.reason,
        v1::StopReason::TargetCost as i32
    );
    assert!(
        p.members.iter().any(|m| m.reason == "TARGET_COST"),
        "{:?}",
        p.members
    );
    // The cancelled members' planners stop: every job slot comes back.
    let all_idle = async {
        for s in &services {
            s.wait_until(|s| s.active_jobs() == 0).await;
        }
    };
    within(10, "the cancelled members stop planning", all_idle).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_portfolio_goes_on_without_a_member_whose_replica_dies() {
    let (_servers, services, p, urls) = three_with_a_fragile_one().await;
    let replicas = fixed(&urls.join(",")).await;
    let client = client_over(replicas);
    let running =
        tokio::spawn(async move { stream_portfolio(&client, tset3(1500, 3), 3, None).await });
    // Once the member behind the proxy is planning and has answered, its replica dies.
    p.until("the fragile member's replica answers", |t| t.answered >= 1)
        .await;
    within(
        20,
        "the fragile member plans",
        services[0].wait_until(|s| s.active_jobs() >= 1),
    )
    .await;
    p.crash();
    let out = running.await.unwrap().expect("two members are enough");
    let failed: Vec<_> = out
        .members
        .iter()
        .filter(|m| m.reason == "FAILED")
        .collect();
    assert_eq!(failed.len(), 1, "{:?}", out.members);
    assert!(out.streamed.finished.plan.is_some());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_portfolio_fails_only_when_every_member_has() {
    let (servers, _services) = planners(1).await;
    let p = proxy(servers[0].url.trim_start_matches("http://").to_string()).await;
    let replicas = fixed(&p.url).await;
    let client = client_over(replicas);
    p.crash();
    let e = stream_portfolio(&client, tset3(200, 0), 2, None)
        .await
        .expect_err("no member can reach a replica");
    assert!(format!("{e:#}").contains("every member"), "{e:#}");
}
