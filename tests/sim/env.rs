//! `kestrel::env`, the loop the Python bindings drive: stepping from outside flies what a
//! trial flies, batches equal single environments, and abandoned episodes let go.

use std::sync::Arc;

use kestrel::env::{Advance, Env, EnvError, advance_all, step_all};
use kestrel::policy::expert::Expert;
use kestrel::trials::{TrialOptions, TrialSpec, run_trial};
use kestrel::vocab::{Command, RendererKind};

use crate::common::shipped;

fn env(map: &str, renderer: Option<RendererKind>) -> Env {
    Env::new(shipped(map), renderer)
}

#[test]
fn the_expert_asked_each_step_flies_the_trial() {
    for (map, seed) in [("test_2.ron", 3), ("test_4.ron", 8)] {
        let mut env = env(map, Some(RendererKind::Cpu));
        env.reset(seed).unwrap();
        let mut expert: Box<dyn kestrel::policy::Policy> = Box::new(Expert::default());
        let mut steps = 0;
        loop {
            let (command, back) = env.ask(expert).unwrap();
            expert = back;
            let step = env.step(command).unwrap();
            steps += 1;
            if step.terminated || step.truncated {
                break;
            }
        }
        let spec = TrialSpec {
            scene: Arc::new(shipped(map)),
            trial: 0,
            seed,
            policy: "expert".into(),
            layout_seed: None,
        };
        let options = TrialOptions {
            renderer: Some(RendererKind::Cpu),
            ..TrialOptions::default()
        };
        let trial = run_trial(&spec, &options, &|_| {}).unwrap();
        let end = env.tick().unwrap();
        assert_eq!(end.outcome, Some(trial.outcome), "{map} seed {seed}");
        assert_eq!(end.farthest_x, trial.farthest_x);
        assert_eq!(end.time_s, trial.time_s);
        assert_eq!(end.min_clearance, trial.min_clearance);
        assert_eq!(steps, trial.trajectory.len() - 1, "one step per decision");
        let last = trial.trajectory.last().unwrap();
        assert_eq!((end.pose.x, end.pose.z), (last.x, last.z));
        assert!(matches!(
            env.step(Command::Straight),
            Err(EnvError::Ended("success"))
        ));
    }
}

#[test]
fn a_batch_steps_as_single_environments_do() {
    let commands = [
        Command::Straight,
        Command::Left,
        Command::Straight,
        Command::Right,
    ];
    let mut batch = [
        env("test_1.ron", Some(RendererKind::Cpu)),
        env("test_3.ron", None),
    ];
    let mut single = [
        env("test_1.ron", Some(RendererKind::Cpu)),
        env("test_3.ron", None),
    ];
    for (i, e) in batch.iter_mut().enumerate() {
        e.reset(i as u64 + 5).unwrap();
    }
    for (i, e) in single.iter_mut().enumerate() {
        e.reset(i as u64 + 5).unwrap();
    }
    assert!(batch[0].tick().unwrap().frame.is_some());
    assert!(
        batch[1].tick().unwrap().frame.is_none(),
        "no camera, no frame"
    );
    // Each environment flies two episodes; the second starts in the batched call that the
    // other environment flies in.
    let mut episodes = [1, 1];
    let mut advances = [Advance::Fly(commands[0]); 2];
    for k in 0..4000 {
        let steps = if k == 0 {
            step_all(&mut batch, &[Some(commands[0]); 2])
        } else {
            advance_all(&mut batch, &advances)
        };
        for i in 0..2 {
            let Some(step) = &steps[i] else {
                continue;
            };
            let step = step.as_ref().unwrap();
            let alone = match advances[i] {
                Advance::Fly(c) => single[i].step(c).unwrap(),
                Advance::Reset(seed) => {
                    single[i].reset(seed).unwrap();
                    assert_eq!(
                        (step.reward, step.terminated),
                        (0.0, false),
                        "a reset scores 0"
                    );
                    step.clone()
                }
                Advance::Stay => unreachable!("a staying environment gives no step"),
            };
            assert_eq!(*step, alone);
            assert_eq!(batch[i].tick(), single[i].tick());
            assert_eq!(batch[i].frame_stack(), single[i].frame_stack());
            advances[i] = match (step.terminated || step.truncated, episodes[i]) {
                (false, _) => Advance::Fly(commands[(k + 1) % commands.len()]),
                (true, 1) => {
                    episodes[i] = 2;
                    Advance::Reset(i as u64 + 50)
                }
                (true, _) => Advance::Stay,
            };
        }
        if advances == [Advance::Stay; 2] {
            break;
        }
    }
    assert_eq!(advances, [Advance::Stay; 2], "both second episodes ended");
}

#[test]
fn resetting_or_dropping_mid_episode_lets_the_episode_go() {
    let mut env = env("test_1.ron", Some(RendererKind::Cpu));
    let first = env.reset(2).unwrap().clone();
    for _ in 0..20 {
        env.step(Command::Straight).unwrap();
    }
    // A reset abandons the running episode and starts the same one again.
    assert_eq!(*env.reset(2).unwrap(), first);
    let stack = env.frame_stack();
    assert_eq!(stack.len(), 15 * 120 * 160);
    assert_eq!(
        &stack[..120 * 160],
        &stack[14 * 120 * 160..],
        "padded with the oldest frame"
    );
    env.step(Command::Straight).unwrap();
    drop(env); // joins the simulation thread; a hang here fails the test by timeout
    let mut fresh = Env::new(shipped("test_1.ron"), None);
    assert!(matches!(
        fresh.step(Command::Straight),
        Err(EnvError::NotReset)
    ));
}

#[test]
fn a_panic_in_the_simulation_is_an_error_not_a_crash() {
    use bevy::prelude::{App, FixedUpdate, Res};
    use kestrel::components::episode::SimClock;
    fn fail_at_one_second(clock: Res<SimClock>) {
        assert!(clock.step < 60, "a user system failed at one second");
    }
    let mut env = env("test_1.ron", None).with_extension(Arc::new(|app: &mut App| {
        app.add_systems(FixedUpdate, fail_at_one_second);
    }));
    env.reset(0).unwrap();
    let error = (0..30)
        .find_map(|_| env.step(Command::Straight).err())
        .expect("the system panics within 30 decisions");
    assert!(
        matches!(&error, EnvError::Panicked(m) if m.contains("failed at one second")),
        "{error}"
    );
    // The environment stays usable: a reset starts over (and meets the panic again later).
    assert!(env.reset(0).is_ok());
}
