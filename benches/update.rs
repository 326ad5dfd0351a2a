//! Criterion bench of one learning update (representation step + SAC step) per method, on
//! Circle with the spec's batch and network sizes. `rili bench update` measures the same.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rili::agents::fill_memory;
use rili::agents::{Agent, AgentConfig, Method};
use rili::envs::{EnvConfig, EnvKind};
use rili::rng::SeededRng;

fn update(c: &mut Criterion) {
    let spec = EnvKind::Circle.build(EnvConfig::default()).spec().clone();
    let mut group = c.benchmark_group("update/circle");
    group.sample_size(30);
    for method in [Method::Rili, Method::Lili, Method::Sac] {
        let mut agent = Agent::new(method, &spec, AgentConfig::new());
        let mut rng = SeededRng::seed_from_u64(0);
        fill_memory(&mut agent, EnvKind::Circle, 300, &mut rng);
        group.bench_function(method.name(), |b| b.iter(|| agent.update(&mut rng)));
    }
    group.finish();
}

criterion_group!(benches, update);
criterion_main!(benches);
