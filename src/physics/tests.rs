//! The wrapper against Box2D itself, and the slot table on its own.

use std::ptr::NonNull;

use super::slots::Slots;
use super::*;

fn ground(world: &mut World) -> BodyId {
    let body = world
        .create_body(&BodyDef {
            kind: BodyKind::Static,
            position: [0.0, 0.0],
            angle: 0.0,
        })
        .unwrap();
    world
        .add_edge(body, [-10.0, 0.0], [10.0, 0.0], &FixtureDef::default())
        .unwrap();
    body
}

fn falling_box(world: &mut World, y: f32) -> BodyId {
    let body = world
        .create_body(&BodyDef {
            kind: BodyKind::Dynamic,
            position: [0.0, y],
            angle: 0.0,
        })
        .unwrap();
    let fixture = FixtureDef {
        density: 1.0,
        ..FixtureDef::default()
    };
    world.add_box(body, 0.5, 0.5, &fixture).unwrap();
    body
}

#[test]
fn a_box_falls_lands_and_reports_contact() {
    let mut world = World::new([0.0, -10.0], true).unwrap();
    let ground = ground(&mut world);
    let body = falling_box(&mut world, 2.0);
    let mut began = false;
    for _ in 0..100 {
        world.step(1.0 / 50.0, 8, 3).unwrap();
        began |= world
            .contact_events()
            .iter()
            .any(|e| e.begin && e.involves(body) && e.involves(ground));
    }
    assert!(began, "the box never touched the ground");
    let state = world.body_state(body).unwrap();
    assert!(
        (state.position[1] - 0.5).abs() < 0.05,
        "resting height {}",
        state.position[1]
    );
    assert_eq!(world.body_count(), 2);
    assert!(world.contact_count() >= 1, "the resting box has no contact");
}

#[test]
fn destroyed_bodies_and_their_joints_become_stale() {
    let mut world = World::new([0.0, -10.0], true).unwrap();
    let a = falling_box(&mut world, 2.0);
    let b = falling_box(&mut world, 4.0);
    let joint = world
        .create_revolute(&RevoluteDef {
            body_a: a,
            body_b: b,
            local_anchor_a: [0.0, 1.0],
            local_anchor_b: [0.0, -1.0],
            reference_angle: 0.0,
            limit: Some((-0.5, 0.5)),
            motor: Some((1.0, 10.0)),
            collide_connected: false,
        })
        .unwrap();
    assert_eq!(world.joint_count(), 1);
    world.destroy_body(a).unwrap();
    assert_eq!(world.joint_count(), 0);
    assert!(matches!(
        world.body_state(a),
        Err(PhysicsError::StaleHandle { .. })
    ));
    assert!(matches!(
        world.joint_angle(joint),
        Err(PhysicsError::StaleHandle { .. })
    ));
    assert!(matches!(
        world.destroy_body(a),
        Err(PhysicsError::StaleHandle { .. })
    ));
    // The slot is reused, but the old handle stays stale.
    let c = falling_box(&mut world, 6.0);
    assert_eq!(c.index, a.index);
    assert!(!world.is_alive(a));
    assert!(world.is_alive(c));
    assert!(world.is_alive(b));
}

#[test]
fn a_destroyed_joint_is_stale_and_its_bodies_live_on() {
    let mut world = World::new([0.0, -10.0], true).unwrap();
    let a = falling_box(&mut world, 2.0);
    let b = falling_box(&mut world, 4.0);
    let def = RevoluteDef {
        body_a: a,
        body_b: b,
        local_anchor_a: [0.0, 1.0],
        local_anchor_b: [0.0, -1.0],
        reference_angle: 0.0,
        limit: None,
        motor: None,
        collide_connected: false,
    };
    let joint = world.create_revolute(&def).unwrap();
    world.destroy_joint(joint).unwrap();
    assert_eq!(world.joint_count(), 0);
    assert!(matches!(
        world.joint_angle(joint),
        Err(PhysicsError::StaleHandle { kind: "joint", .. })
    ));
    assert!(world.destroy_joint(joint).is_err());
    assert!(world.is_alive(a) && world.is_alive(b));
    // The slot is reused; the old handle stays stale, the new one works, and destroying
    // a body later retires only the joint that is still attached.
    let again = world.create_revolute(&def).unwrap();
    assert_eq!(again.index, joint.index);
    assert!(world.joint_angle(joint).is_err());
    assert!(world.joint_angle(again).is_ok());
    world.destroy_body(b).unwrap();
    assert!(world.joint_angle(again).is_err());
    assert_eq!(world.joint_count(), 0);
}

#[test]
fn handles_from_another_world_are_refused() {
    let mut one = World::new([0.0, -10.0], true).unwrap();
    let mut two = World::new([0.0, -10.0], true).unwrap();
    let body = falling_box(&mut one, 1.0);
    let _ = falling_box(&mut two, 1.0);
    assert!(two.body_state(body).is_err());
    assert!(one.body_state(body).is_ok());
}

#[test]
fn ray_cast_filters_by_category_and_finds_the_closest() {
    let mut world = World::new([0.0, -10.0], true).unwrap();
    ground(&mut world);
    let hidden = world
        .create_body(&BodyDef {
            kind: BodyKind::Static,
            position: [0.0, 0.0],
            angle: 0.0,
        })
        .unwrap();
    let invisible = FixtureDef {
        category_bits: 0x0020,
        ..FixtureDef::default()
    };
    world
        .add_edge(hidden, [-10.0, 1.0], [10.0, 1.0], &invisible)
        .unwrap();
    let hit = world
        .ray_cast_closest([0.0, 2.0], [0.0, -2.0], 0x0001)
        .unwrap();
    assert!(
        (hit.fraction - 0.5).abs() < 1e-6,
        "fraction {}",
        hit.fraction
    );
    let hit = world
        .ray_cast_closest([0.0, 2.0], [0.0, -2.0], 0x0020)
        .unwrap();
    assert!(
        (hit.fraction - 0.25).abs() < 1e-6,
        "fraction {}",
        hit.fraction
    );
    assert!(world
        .ray_cast_closest([0.0, 2.0], [0.0, 1.5], 0x0001)
        .is_none());
}

#[test]
fn bad_polygons_and_values_are_refused() {
    let mut world = World::new([0.0, -10.0], true).unwrap();
    let body = falling_box(&mut world, 1.0);
    let f = FixtureDef::default();
    assert!(world
        .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0]], &f)
        .is_err());
    assert!(world
        .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], &f)
        .is_err());
    assert!(world
        .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0], [f32::NAN, 1.0]], &f)
        .is_err());
    assert!(world
        .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], &f)
        .is_ok());
    assert!(world
        .apply_force_to_center(body, [f32::INFINITY, 0.0], true)
        .is_err());
    assert_eq!(world.fixture_count(body).unwrap(), 2);
    // Box2D lists fixtures newest first.
    assert_eq!(world.polygon_vertices(body).unwrap().len(), 3);
}

#[test]
fn mass_data_round_trips() {
    let mut world = World::new([0.0, -10.0], true).unwrap();
    let body = falling_box(&mut world, 1.0);
    let data = MassData {
        mass: 2.0,
        center: [0.0, 0.0],
        inertia: 0.5,
    };
    world.set_mass_data(body, &data).unwrap();
    assert_eq!(world.mass_data(body).unwrap(), data);
}

/// A stand-in for a Box2D object: the slot table stores and returns pointers, never follows them.
fn object(n: &mut u8) -> NonNull<u8> {
    NonNull::from(n)
}

type Table = Slots<BodyId, u8, &'static str>;

#[test]
fn a_removed_slot_refuses_its_handle() {
    let (mut a, mut b) = (1u8, 2u8);
    let mut table = Table::new(7);
    let first = table.insert(object(&mut a), "first");
    let second = table.insert(object(&mut b), "second");
    assert_eq!(table.get(first), Ok(object(&mut a)));
    assert_eq!(table.remove(first), Ok((object(&mut a), "first")));
    assert_eq!(
        table.get(first),
        Err(PhysicsError::StaleHandle {
            kind: "body",
            index: first.index,
            generation: first.generation,
        })
    );
    assert!(table.remove(first).is_err());
    assert_eq!(table.data_mut(first.index), None);
    assert_eq!(table.get(second), Ok(object(&mut b)));
    assert_eq!(table.data_mut(second.index), Some(&mut "second"));
}

#[test]
fn a_reused_slot_bumps_its_generation() {
    let (mut a, mut b, mut c) = (1u8, 2u8, 3u8);
    let mut table = Table::new(7);
    let first = table.insert(object(&mut a), "first");
    let other = table.insert(object(&mut c), "other");
    table.remove(first).unwrap();
    assert_eq!(table.next_index(), first.index);
    let again = table.insert(object(&mut b), "again");
    assert_eq!(again.index, first.index);
    assert_eq!(again.generation, first.generation + 1);
    assert!(table.get(first).is_err());
    assert_eq!(table.get(again), Ok(object(&mut b)));
    assert_eq!(table.handle_at(first.index), again);
    // Nothing vacant: the next slot is a new one.
    assert_eq!(table.next_index(), other.index + 1);
    // The last slot vacated is the first reused.
    table.remove(again).unwrap();
    table.remove(other).unwrap();
    let last = table.insert(object(&mut a), "last");
    assert_eq!(
        (last.index, last.generation),
        (other.index, other.generation + 1)
    );
    let first_again = table.insert(object(&mut b), "first again");
    assert_eq!(first_again.index, first.index);
    assert_eq!(first_again.generation, first.generation + 2);
    assert!(table.get(again).is_err());
}

#[test]
fn foreign_and_out_of_range_handles_are_refused() {
    let mut a = 1u8;
    let mut table = Table::new(7);
    let mine = table.insert(object(&mut a), "mine");
    let mut other_world = Table::new(8);
    let theirs = other_world.insert(object(&mut a), "theirs");
    // Same index and generation, other world.
    assert_eq!(
        (theirs.index, theirs.generation),
        (mine.index, mine.generation)
    );
    assert!(table.get(theirs).is_err());
    assert!(table.remove(theirs).is_err());
    assert_eq!(table.get(mine), Ok(object(&mut a)));
    let beyond = BodyId { index: 5, ..mine };
    assert!(table.get(beyond).is_err());
    assert!(table.remove(beyond).is_err());
    assert_eq!(table.data_mut(5), None);
    // A handle made up for an index not yet in use stays stale once that slot is filled.
    let made_up = table.handle_at(1);
    let filled = table.insert(object(&mut a), "filled");
    assert_eq!(filled.index, made_up.index);
    assert!(table.get(made_up).is_err());
    assert!(table.get(filled).is_ok());
}
