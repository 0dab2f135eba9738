/* A small C interface over Box2D, just wide enough for BipedalWalker.
 *
 * The same header serves both backends: Debian's Box2D 2.4.1 (default) and the Box2D r253
 * sources bundled with pybox2d (cargo feature `gym-exact`). bindgen reads this file only.
 *
 * Contacts are recorded inside C++ during w2_world_step and drained by the caller afterwards,
 * so no foreign code ever runs inside Box2D's callbacks. No function here throws.
 */
#ifndef WALKER_BOX2D_H
#define WALKER_BOX2D_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
#define W2_NOEXCEPT noexcept
extern "C" {
#else
#define W2_NOEXCEPT
#endif

typedef struct w2_world w2_world;
typedef struct w2_body w2_body;
typedef struct w2_joint w2_joint;

typedef struct w2_vec2 {
    float x;
    float y;
} w2_vec2;

enum {
    W2_STATIC_BODY = 0,
    W2_DYNAMIC_BODY = 2
};

typedef struct w2_body_def {
    int32_t body_type;
    w2_vec2 position;
    float angle;
    /* Stored in the b2Body's user data and reported back in contact events. */
    uint64_t user_data;
} w2_body_def;

typedef struct w2_fixture_props {
    float density;
    float friction;
    float restitution;
    uint16_t category_bits;
    uint16_t mask_bits;
    int16_t group_index;
} w2_fixture_props;

typedef struct w2_mass_data {
    float mass;
    w2_vec2 center;
    /* Rotational inertia about the body origin, as b2MassData holds it. */
    float inertia;
} w2_mass_data;

typedef struct w2_body_state {
    w2_vec2 position;
    float angle;
    w2_vec2 linear_velocity;
    float angular_velocity;
} w2_body_state;

typedef struct w2_revolute_def {
    w2_body *body_a;
    w2_body *body_b;
    w2_vec2 local_anchor_a;
    w2_vec2 local_anchor_b;
    float reference_angle;
    int32_t enable_limit;
    float lower_angle;
    float upper_angle;
    int32_t enable_motor;
    float motor_speed;
    float max_motor_torque;
    int32_t collide_connected;
} w2_revolute_def;

typedef struct w2_contact_event {
    uint64_t user_a;
    uint64_t user_b;
    /* 1 for BeginContact, 0 for EndContact. */
    int32_t begin;
} w2_contact_event;

typedef struct w2_ray_hit {
    int32_t hit;
    float fraction;
    w2_vec2 point;
} w2_ray_hit;

/* Human-readable name of the compiled physics backend, static storage. */
const char *w2_backend_name(void) W2_NOEXCEPT;

/* NULL when memory is exhausted. */
w2_world *w2_world_new(w2_vec2 gravity, int32_t allow_sleep) W2_NOEXCEPT;
void w2_world_free(w2_world *world) W2_NOEXCEPT;
/* Returns 0 when recording a contact event failed for lack of memory, 1 otherwise. */
int32_t w2_world_step(w2_world *world, float dt, int32_t velocity_iterations,
                      int32_t position_iterations) W2_NOEXCEPT;
int32_t w2_world_body_count(const w2_world *world) W2_NOEXCEPT;
int32_t w2_world_joint_count(const w2_world *world) W2_NOEXCEPT;
int32_t w2_world_contact_count(const w2_world *world) W2_NOEXCEPT;

/* Events recorded since the last clear, in the order Box2D reported them. */
size_t w2_world_contact_event_count(const w2_world *world) W2_NOEXCEPT;
const w2_contact_event *w2_world_contact_events(const w2_world *world) W2_NOEXCEPT;
void w2_world_clear_contact_events(w2_world *world) W2_NOEXCEPT;
/* While off, contact callbacks record nothing (pybox2d's `contactListener = None`). */
void w2_world_set_contact_recording(w2_world *world, int32_t on) W2_NOEXCEPT;

/* Ray cast reporting the closest hit among fixtures whose category bits intersect
 * `category_mask`; other fixtures are ignored (the callback returns -1 for them). */
w2_ray_hit w2_world_ray_cast_closest(w2_world *world, w2_vec2 p1, w2_vec2 p2,
                                     uint16_t category_mask) W2_NOEXCEPT;

w2_body *w2_body_create(w2_world *world, const w2_body_def *def) W2_NOEXCEPT;
/* Destroys the body with its fixtures and every joint attached to it. */
void w2_body_destroy(w2_world *world, w2_body *body) W2_NOEXCEPT;
/* Polygon vertices are in body coordinates, 3..=8 of them, forming a convex polygon with area. */
int32_t w2_body_add_polygon(w2_body *body, const w2_vec2 *vertices, int32_t count,
                            const w2_fixture_props *props) W2_NOEXCEPT;
int32_t w2_body_add_box(w2_body *body, float half_width, float half_height,
                        const w2_fixture_props *props) W2_NOEXCEPT;
/* Two-sided edge segment. */
int32_t w2_body_add_edge(w2_body *body, w2_vec2 v1, w2_vec2 v2, const w2_fixture_props *props) W2_NOEXCEPT;
void w2_body_set_mass_data(w2_body *body, const w2_mass_data *data) W2_NOEXCEPT;
w2_mass_data w2_body_get_mass_data(const w2_body *body) W2_NOEXCEPT;
void w2_body_apply_force_to_center(w2_body *body, w2_vec2 force, int32_t wake) W2_NOEXCEPT;
w2_body_state w2_body_get_state(const w2_body *body) W2_NOEXCEPT;
int32_t w2_body_fixture_count(const w2_body *body) W2_NOEXCEPT;
/* Vertices of the body's first polygon fixture in body coordinates; returns how many were
 * written (at most `capacity`), 0 when the body has no polygon fixture. */
int32_t w2_body_polygon_vertices(const w2_body *body, w2_vec2 *out, int32_t capacity) W2_NOEXCEPT;

w2_joint *w2_revolute_create(w2_world *world, const w2_revolute_def *def) W2_NOEXCEPT;
void w2_joint_destroy(w2_world *world, w2_joint *joint) W2_NOEXCEPT;
float w2_revolute_angle(const w2_joint *joint) W2_NOEXCEPT;
float w2_revolute_speed(const w2_joint *joint) W2_NOEXCEPT;
void w2_revolute_set_motor_speed(w2_joint *joint, float speed) W2_NOEXCEPT;
void w2_revolute_set_max_motor_torque(w2_joint *joint, float torque) W2_NOEXCEPT;

#ifdef __cplusplus
}
#endif

#endif
