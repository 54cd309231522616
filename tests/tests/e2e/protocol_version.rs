//! Two binaries of different protocol versions refuse to connect, with a clear error.
//! This test plays a process built against protocol v0: it creates the run's sensor
//! service with its own (older) Sensor type; the real `plant-sim` must then refuse.

use iceoryx2::prelude::*;
use shaketable::config::RunConfig;
use shaketable_tests::procs::*;

/// The same layout under another protocol version's name.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("shaketable/v0/Sensor")]
struct SensorV0 {
    words: [u64; 14],
}

#[test]
fn a_binary_of_another_protocol_version_is_refused_by_name() {
    let _machine = shaketable_tests::procs::shared();
    let dir = scratch("version");
    let mut cfg = RunConfig::default();
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let id = run_id("version");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = protocol::services::topic_service(&id, protocol::services::Topic::Sensor);
    let service = node
        .service_builder(&name.as_str().try_into().unwrap())
        .publish_subscribe::<SensorV0>()
        .open_or_create()
        .unwrap();
    let _publisher = service.publisher_builder().create().unwrap();
    let child = std::process::Command::new(bin("plant-sim"))
        .args(["--run-id", &id, "--config", config.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = wait_output(child, 60);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "plant-sim connected to a v0 service: {err}"
    );
    assert!(
        err.contains(&format!("protocol v{}", protocol::PROTOCOL_VERSION))
            && err.contains("different protocol versions"),
        "{err}"
    );
}
