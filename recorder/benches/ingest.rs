//! Recorder ingest: Sensor messages from iceoryx2 shared memory into a zstd MCAP file,
//! beside the bare `mcap` writer writing the same pre-encoded messages, same options, same
//! run. `cargo bench -p shaketable-recorder --bench ingest`.

use std::collections::BTreeMap;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use iceoryx2::prelude::*;
use protocol::Sensor;
use protocol::services::Topic;
use shaketable_recorder::schema::{cdr, schema};
use shaketable_recorder::writer::RecordingWriter;

const N: u64 = 20_000;

fn sensor(k: u64) -> Sensor {
    Sensor {
        cycle: k,
        publish_ns: k * 100_000,
        acceleration_m_s2: (k as f64 * 0.01).sin(),
        displacement_m: (k as f64 * 0.001).cos() * 1e-3,
        ..Sensor::default()
    }
}

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("shaketable-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut g = c.benchmark_group("recorder_ingest");
    g.throughput(Throughput::Elements(N));
    g.sample_size(10);

    g.bench_function("bare mcap writer (pre-encoded)", |b| {
        let mut body = Vec::new();
        b.iter(|| {
            let f = std::fs::File::create(dir.join("bare.mcap")).unwrap();
            let mut w = mcap::WriteOptions::new()
                .compression(Some(mcap::Compression::Zstd))
                .chunk_size(Some(shaketable_recorder::writer::CHUNK_BYTES))
                .compression_threads(0)
                .create(std::io::BufWriter::with_capacity(1 << 20, f))
                .unwrap();
            let (name, text) = schema(Topic::Sensor);
            let sid = w.add_schema(name, "ros2msg", text.as_bytes()).unwrap();
            let ch = w
                .add_channel(sid, "/sensor", "cdr", &BTreeMap::new())
                .unwrap();
            for k in 0..N {
                let s = sensor(k);
                cdr(&s, &mut body);
                let h = mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: k as u32,
                    log_time: s.publish_ns,
                    publish_time: s.publish_ns,
                };
                w.write_to_known_channel(&h, &body).unwrap();
            }
            w.finish().unwrap();
        })
    });

    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = format!("shaketable/bench{}/sensor", std::process::id());
    let service = node
        .service_builder(&name.as_str().try_into().unwrap())
        .publish_subscribe::<Sensor>()
        .subscriber_max_buffer_size(4096)
        .enable_safe_overflow(true)
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let subscriber = service
        .subscriber_builder()
        .buffer_size(4096)
        .create()
        .unwrap();
    g.bench_function("shared memory -> RecordingWriter", |b| {
        b.iter(|| {
            let mut w = RecordingWriter::create(&dir.join("ours.mcap"), &BTreeMap::new()).unwrap();
            for k in 0..N {
                publisher.send_copy(sensor(k)).unwrap();
                let s = subscriber.receive().unwrap().unwrap();
                w.write(s.publish_ns, &*s).unwrap();
            }
            w.finish("recorder", &BTreeMap::new()).unwrap();
        })
    });
    g.finish();
    let bytes = std::fs::metadata(dir.join("ours.mcap"))
        .map(|m| m.len())
        .unwrap_or(0);
    eprintln!(
        "RESULT ours.mcap: {bytes} bytes for {N} sensor messages = {:.1} B/message",
        bytes as f64 / N as f64
    );
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
