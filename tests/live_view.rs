//! The live view over a real loopback WebSocket: a Foxglove client (the
//! `foxglove.sdk.v1` protocol, spoken here by hand) connects to a running
//! demo, subscribes, gets scene and tick messages that validate against the
//! schemas the recording uses, reads a parameter, stops every robot and
//! resumes them.

use futures_util::{SinkExt, StreamExt};
use puzzleswarm::record::channels::{CommandCause, Commands, Topic};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::time::Duration;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;

mod common;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// Connects, retrying while the demo's lab and station start.
async fn connect(port: u16) -> Ws {
    for _ in 0..100 {
        let mut req = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .unwrap();
        req.headers_mut()
            .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
        if let Ok((ws, resp)) = tokio_tungstenite::connect_async(req).await {
            assert_eq!(resp.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");
            return ws;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("the live view never answered on port {port}");
}

/// A message from the server: text JSON, or binary (opcode, bytes after).
enum In {
    Text(Value),
    Data { subscription: u32, payload: Value },
    ServiceResponse { call: u32, payload: Vec<u8> },
}

async fn next(ws: &mut Ws) -> In {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .expect("a message within 10 s")
            .expect("the stream is open")
            .unwrap();
        match m {
            Message::Text(t) => return In::Text(serde_json::from_str(&t).unwrap()),
            Message::Binary(b) if b.first() == Some(&1) => {
                let subscription = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let payload = serde_json::from_slice(&b[13..]).unwrap();
                return In::Data {
                    subscription,
                    payload,
                };
            }
            Message::Binary(b) if b.first() == Some(&3) => {
                let call = u32::from_le_bytes(b[5..9].try_into().unwrap());
                let enc = u32::from_le_bytes(b[9..13].try_into().unwrap()) as usize;
                return In::ServiceResponse {
                    call,
                    payload: b[13 + enc..].to_vec(),
                };
            }
            _ => {}
        }
    }
}

/// A service call: opcode 2, service id, call id, encoding, payload.
fn call(service: u32, call: u32) -> Message {
    let mut b = vec![2u8];
    b.extend_from_slice(&service.to_le_bytes());
    b.extend_from_slice(&call.to_le_bytes());
    b.extend_from_slice(&4u32.to_le_bytes());
    b.extend_from_slice(b"json{}");
    Message::Binary(b.into())
}

/// What a server advertised on connecting.
struct Advertised {
    /// Its `capabilities`.
    capabilities: Vec<Value>,
    /// Each channel, by topic.
    channels: HashMap<String, Value>,
    /// Each service's id, by name.
    services: HashMap<String, u32>,
}

/// Reads until serverInfo, a channel for every topic and `services`
/// services have been advertised.
async fn advertised(ws: &mut Ws, services: usize) -> Advertised {
    let mut ad = Advertised {
        capabilities: Vec::new(),
        channels: HashMap::new(),
        services: HashMap::new(),
    };
    let mut info = false;
    while ad.channels.len() < Topic::ALL.len() || ad.services.len() < services || !info {
        let In::Text(m) = next(ws).await else {
            continue;
        };
        match m["op"].as_str() {
            Some("serverInfo") => {
                ad.capabilities = m["capabilities"].as_array().unwrap().clone();
                info = true;
            }
            Some("advertise") => {
                for c in m["channels"].as_array().unwrap() {
                    ad.channels
                        .insert(c["topic"].as_str().unwrap().to_string(), c.clone());
                }
            }
            Some("advertiseServices") => {
                for s in m["services"].as_array().unwrap() {
                    ad.services.insert(
                        s["name"].as_str().unwrap().to_string(),
                        s["id"].as_u64().unwrap() as u32,
                    );
                }
            }
            _ => {}
        }
    }
    ad
}

/// Subscribes to `topics`, each under its index as the subscription id.
async fn subscribe(ws: &mut Ws, ad: &Advertised, topics: &[Topic]) {
    let subscriptions: Vec<Value> = topics
        .iter()
        .enumerate()
        .map(|(k, t)| json!({"id": k, "channelId": ad.channels[t.name()]["id"]}))
        .collect();
    ws.send(Message::Text(
        json!({"op": "subscribe", "subscriptions": subscriptions})
            .to_string()
            .into(),
    ))
    .await
    .unwrap();
}

/// The next message on one of `topics` (subscribed by [`subscribe`]),
/// checked against the recording's schema of its topic.
async fn next_data(ws: &mut Ws, topics: &[Topic]) -> (Topic, Value) {
    loop {
        if let In::Data {
            subscription,
            payload,
        } = next(ws).await
        {
            let topic = topics[subscription as usize];
            common::validate(&topic.schema(), &payload, topic.name()).unwrap();
            return (topic, payload);
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foxglove_client_watches_stops_and_resumes_a_demo() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let opts = puzzleswarm::demo::DemoOptions {
        time_limit: 15.0,
        live: Some(format!("127.0.0.1:{port}").parse().unwrap()),
        ..Default::default()
    };
    let demo = tokio::spawn(async move { puzzleswarm::demo::run_demo(&opts).await });
    let mut ws = connect(port).await;

    // serverInfo, channel and service advertisements
    let ad = advertised(&mut ws, 2).await;
    let services = &ad.services;
    assert!(
        ad.capabilities.contains(&json!("services")),
        "{:?}",
        ad.capabilities
    );
    for t in Topic::ALL {
        let c = &ad.channels[t.name()];
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaName"], t.schema_name());
        let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
        assert_eq!(schema, t.schema(), "{}: the recording's schema", t.name());
    }
    let topics = [Topic::Scene, Topic::Tick, Topic::Commands];
    subscribe(&mut ws, &ad, &topics).await;

    // scene and tick messages arrive and validate; a moving command too
    let (mut scenes, mut ticks, mut moving) = (0, 0, false);
    while scenes < 2 || ticks < 10 || !moving {
        let (topic, payload) = next_data(&mut ws, &topics).await;
        match topic {
            Topic::Scene => scenes += 1,
            Topic::Tick => ticks += 1,
            _ => {
                let c: Commands = serde_json::from_value(payload).unwrap();
                moving |= c.commands.iter().any(|w| w.left != 0 || w.right != 0);
            }
        }
    }

    // a parameter read
    ws.send(Message::Text(
        json!({"op": "getParameters", "parameterNames": ["control.align.k_rho"], "id": "q"})
            .to_string()
            .into(),
    ))
    .await
    .unwrap();

    // stop: an operator round of 0,0 to every robot, then only stops
    ws.send(call(services["/operator/stop"], 7)).await.unwrap();
    let (mut answered, mut stopped, mut held_ticks, mut parameter) = (false, false, 0, None);
    while !answered || !stopped || held_ticks < 20 || parameter.is_none() {
        match next(&mut ws).await {
            In::ServiceResponse { call, payload } => {
                assert_eq!(call, 7);
                let reply: Value = serde_json::from_slice(&payload).unwrap();
                assert_eq!(reply["stopped"], true);
                answered = true;
            }
            In::Text(m) if m["op"] == "parameterValues" => parameter = Some(m),
            In::Data {
                subscription,
                payload,
            } if topics[subscription as usize] == Topic::Commands => {
                let c: Commands = serde_json::from_value(payload).unwrap();
                let all_stop = c.commands.iter().all(|w| w.left == 0 && w.right == 0);
                if c.cause == CommandCause::Operator {
                    assert!(all_stop);
                    stopped = true;
                } else if stopped {
                    assert!(all_stop, "a robot was driven while stopped: {c:?}");
                    held_ticks += 1;
                }
            }
            _ => {}
        }
    }
    let p = parameter.unwrap();
    assert_eq!(p["id"], "q");
    assert_eq!(p["parameters"][0]["name"], "control.align.k_rho");
    assert!(p["parameters"][0]["value"].as_f64().unwrap() > 0.0, "{p}");

    // resume: the controller drives again
    ws.send(call(services["/operator/resume"], 8))
        .await
        .unwrap();
    let mut driving = false;
    while !driving {
        if let In::Data {
            subscription,
            payload,
        } = next(&mut ws).await
        {
            if topics[subscription as usize] == Topic::Commands {
                let c: Commands = serde_json::from_value(payload).unwrap();
                driving = c.cause == CommandCause::Tick
                    && c.commands.iter().any(|w| w.left != 0 || w.right != 0);
            }
        }
    }
    drop(ws);
    let outcome = demo.await.unwrap().unwrap();
    assert!(outcome.station.stats.ticks > 0);
    assert!(
        outcome.lab.last_commands.iter().all(|c| c.is_stop()),
        "robots left stopped"
    );
}

/// The shipped layout names only channels the station serves, the
/// operator services and existing fields of `/control/tick`.
#[test]
fn the_shipped_layout_names_only_served_topics_and_services() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/foxglove-layout.json"
    ))
    .unwrap();
    let layout: Value = serde_json::from_str(&text).unwrap();
    let topics: Vec<&str> = Topic::ALL.iter().map(|t| t.name()).collect();
    let mut named = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        let mut paths: Vec<String> = Vec::new();
        if let Some(t) = panel["topicPath"].as_str() {
            paths.push(t.into());
        }
        for p in panel["paths"].as_array().into_iter().flatten() {
            paths.push(p["value"].as_str().unwrap().into());
        }
        paths.extend(
            panel["topics"]
                .as_object()
                .into_iter()
                .flatten()
                .map(|(k, _)| k.clone()),
        );
        for p in &paths {
            let topic = p.split('.').next().unwrap();
            assert!(topics.contains(&topic), "{id}: {p}");
            named += 1;
        }
        if let Some(s) = panel["serviceName"].as_str() {
            assert!(
                ["/operator/stop", "/operator/resume"].contains(&s),
                "{id}: {s}"
            );
            named += 1;
        }
        // every panel placed in the layout tree is configured
        assert!(
            text.matches(&format!("\"{id}\"")).count() >= 2,
            "{id} is not placed"
        );
    }
    assert!(named >= 8);
    // the plotted tick fields exist in the tick's schema
    let tick = Topic::Tick.schema();
    assert!(tick["properties"]["tick_time_s"].is_object());
    assert!(tick["properties"]["report"].is_object());
}

/// `sim-lab --live`: the true world on the recording's channels, a latch
/// shown on `/events` as it happens, and no operator services.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_sim_lab_shows_its_true_world_and_its_latches() {
    use puzzleswarm::geometry::Pose;
    use puzzleswarm::sim::lab::{demo_robots, Lab, LabConfig};
    let sink = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    // p11 stands just ahead of p12 and will back into it
    let starts = [Pose::new(0.051, 0.0, 0.0), Pose::new(0.0, 0.0, 0.0)];
    let cfg = LabConfig::loopback(sink.local_addr().unwrap(), 1, demo_robots(&starts, 0, 0));
    let mut lab = Lab::bind(cfg).await.unwrap();
    let robots = lab.robot_addresses();
    let view = puzzleswarm::live::LiveView::start("127.0.0.1:0".parse().unwrap(), &json!({}), None)
        .await
        .unwrap();
    let view = std::sync::Arc::new(view);
    lab.serve_live(view.clone());
    let (stop, stopped) = tokio::sync::watch::channel(false);
    let run = tokio::spawn(lab.run(stopped));
    let mut ws = connect(view.address().port()).await;

    let ad = advertised(&mut ws, 0).await;
    assert!(
        !ad.capabilities.contains(&json!("services")) && ad.services.is_empty(),
        "the lab offers no services: {:?}",
        ad.capabilities
    );
    let topics = [Topic::Scene, Topic::Event];
    subscribe(&mut ws, &ad, &topics).await;

    let driver = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let send = |cmd: puzzleswarm::drive::WheelCommand| {
        let line = puzzleswarm::wire::command::encode(cmd);
        let (driver, to) = (&driver, robots[0]);
        async move { driver.send_to(line.as_bytes(), to).await.unwrap() }
    };
    let (mut scene, mut latched) = (None, None);
    while scene.is_none() || latched.is_none() {
        let (topic, payload) = next_data(&mut ws, &topics).await;
        match topic {
            Topic::Scene if scene.is_none() => {
                scene = Some(payload);
                send(puzzleswarm::drive::WheelCommand {
                    left: -100,
                    right: -100,
                })
                .await;
            }
            Topic::Event if payload["kind"] == "latched" => latched = Some(payload),
            _ => {}
        }
    }
    send(puzzleswarm::drive::WheelCommand::STOP).await;
    // the firmware answers with what it applied: wait for the stop's
    let stop_line = puzzleswarm::wire::command::encode(puzzleswarm::drive::WheelCommand::STOP);
    let mut buf = [0u8; 64];
    loop {
        let (len, _) = tokio::time::timeout(Duration::from_secs(5), driver.recv_from(&mut buf))
            .await
            .expect("the robot answers")
            .unwrap();
        if buf[..len] == *stop_line.as_bytes() {
            break;
        }
    }
    let scene = scene.unwrap();
    let ids: Vec<&str> = scene["entities"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["id"].as_str())
        .collect();
    assert!(ids.contains(&"p11") && ids.contains(&"p12"), "{ids:?}");
    assert_eq!(latched.unwrap()["detail"], "p11–p12");
    drop(ws);
    stop.send(true).unwrap();
    let stats = run.await.unwrap();
    view.stop().await;
    assert_eq!(stats.latches, 1);
    assert!(
        stats.last_commands.iter().all(|c| c.is_stop()),
        "robots left stopped"
    );
}
