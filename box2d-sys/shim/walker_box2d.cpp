// The C shim over Box2D. Compiled by box2d-sys/build.rs against Debian's Box2D 2.4.1, or, with
// W2_GYM_EXACT defined, against pybox2d's bundled Box2D r253 sources.
//
// Every function is noexcept: nothing may unwind into the Rust caller. Memory failures in the
// contact recorder are remembered and reported by w2_world_step instead of thrown.

#include "walker_box2d.h"

#include <new>
#include <vector>

#ifdef W2_GYM_EXACT
#include <Box2D/Box2D.h>
typedef float32 w2_real;
#define W2_BACKEND_NAME "box2d r253 (gym-exact)"
#else
#include <box2d/box2d.h>
typedef float w2_real;
#define W2_BACKEND_NAME "box2d 2.4.1 (Debian)"
#endif

namespace {

inline b2Vec2 to_b2(w2_vec2 v) { return b2Vec2(v.x, v.y); }
inline w2_vec2 from_b2(const b2Vec2 &v) {
    w2_vec2 out;
    out.x = v.x;
    out.y = v.y;
    return out;
}

inline uint64_t body_user(const b2Body *body) {
#ifdef W2_GYM_EXACT
    return static_cast<uint64_t>(reinterpret_cast<uintptr_t>(body->GetUserData()));
#else
    return static_cast<uint64_t>(const_cast<b2Body *>(body)->GetUserData().pointer);
#endif
}

class ContactRecorder : public b2ContactListener {
  public:
    std::vector<w2_contact_event> events;
    bool recording = true;
    bool out_of_memory = false;

    void BeginContact(b2Contact *contact) override { record(contact, 1); }
    void EndContact(b2Contact *contact) override { record(contact, 0); }

  private:
    void record(b2Contact *contact, int32_t begin) noexcept {
        if (!recording) {
            return;
        }
        w2_contact_event event;
        event.user_a = body_user(contact->GetFixtureA()->GetBody());
        event.user_b = body_user(contact->GetFixtureB()->GetBody());
        event.begin = begin;
        try {
            events.push_back(event);
        } catch (...) {
            out_of_memory = true;
        }
    }
};

// Closest hit among fixtures whose category intersects the mask, exactly like Gymnasium's
// LidarCallback: other fixtures are skipped (-1), a hit clips the ray (return its fraction).
class ClosestHit : public b2RayCastCallback {
  public:
    explicit ClosestHit(uint16_t mask) : mask_(mask) {
        result.hit = 0;
        result.fraction = 1.0f;
        result.point.x = 0.0f;
        result.point.y = 0.0f;
    }
    w2_ray_hit result;

    w2_real ReportFixture(b2Fixture *fixture, const b2Vec2 &point, const b2Vec2 &,
                          w2_real fraction) override {
        if ((fixture->GetFilterData().categoryBits & mask_) == 0) {
            return -1.0f;
        }
        result.hit = 1;
        result.point = from_b2(point);
        result.fraction = fraction;
        return fraction;
    }

  private:
    uint16_t mask_;
};

b2FixtureDef fixture_def(const b2Shape *shape, const w2_fixture_props *props) {
    b2FixtureDef def;
    def.shape = shape;
    def.density = props->density;
    def.friction = props->friction;
    def.restitution = props->restitution;
    def.filter.categoryBits = props->category_bits;
    def.filter.maskBits = props->mask_bits;
    def.filter.groupIndex = props->group_index;
    return def;
}

inline b2Body *as_body(w2_body *body) { return reinterpret_cast<b2Body *>(body); }
inline const b2Body *as_body(const w2_body *body) { return reinterpret_cast<const b2Body *>(body); }
inline b2RevoluteJoint *as_revolute(w2_joint *joint) {
    return static_cast<b2RevoluteJoint *>(reinterpret_cast<b2Joint *>(joint));
}
inline const b2RevoluteJoint *as_revolute(const w2_joint *joint) {
    return static_cast<const b2RevoluteJoint *>(reinterpret_cast<const b2Joint *>(joint));
}

}  // namespace

struct w2_world {
    explicit w2_world(const b2Vec2 &gravity) : world(gravity) { world.SetContactListener(&recorder); }
    ContactRecorder recorder;
    b2World world;
};

extern "C" {

const char *w2_backend_name(void) noexcept { return W2_BACKEND_NAME; }

w2_world *w2_world_new(w2_vec2 gravity, int32_t allow_sleep) noexcept {
    w2_world *world = new (std::nothrow) w2_world(to_b2(gravity));
    if (world != nullptr) {
        world->world.SetAllowSleeping(allow_sleep != 0);
    }
    return world;
}

void w2_world_free(w2_world *world) noexcept { delete world; }

int32_t w2_world_step(w2_world *world, float dt, int32_t velocity_iterations,
                      int32_t position_iterations) noexcept {
    world->world.Step(dt, velocity_iterations, position_iterations);
    if (world->recorder.out_of_memory) {
        world->recorder.out_of_memory = false;
        return 0;
    }
    return 1;
}

int32_t w2_world_body_count(const w2_world *world) noexcept { return world->world.GetBodyCount(); }
int32_t w2_world_joint_count(const w2_world *world) noexcept {
    return world->world.GetJointCount();
}
int32_t w2_world_contact_count(const w2_world *world) noexcept {
    return world->world.GetContactCount();
}

size_t w2_world_contact_event_count(const w2_world *world) noexcept {
    return world->recorder.events.size();
}

const w2_contact_event *w2_world_contact_events(const w2_world *world) noexcept {
    return world->recorder.events.data();
}

void w2_world_clear_contact_events(w2_world *world) noexcept { world->recorder.events.clear(); }

void w2_world_set_contact_recording(w2_world *world, int32_t on) noexcept {
    world->recorder.recording = on != 0;
}

w2_ray_hit w2_world_ray_cast_closest(w2_world *world, w2_vec2 p1, w2_vec2 p2,
                                     uint16_t category_mask) noexcept {
    ClosestHit callback(category_mask);
    world->world.RayCast(&callback, to_b2(p1), to_b2(p2));
    return callback.result;
}

w2_body *w2_body_create(w2_world *world, const w2_body_def *def) noexcept {
    b2BodyDef body_def;
    body_def.type = def->body_type == W2_DYNAMIC_BODY ? b2_dynamicBody : b2_staticBody;
    body_def.position = to_b2(def->position);
    body_def.angle = def->angle;
#ifdef W2_GYM_EXACT
    body_def.userData = reinterpret_cast<void *>(static_cast<uintptr_t>(def->user_data));
#else
    body_def.userData.pointer = static_cast<uintptr_t>(def->user_data);
#endif
    return reinterpret_cast<w2_body *>(world->world.CreateBody(&body_def));
}

void w2_body_destroy(w2_world *world, w2_body *body) noexcept {
    world->world.DestroyBody(as_body(body));
}

int32_t w2_body_add_polygon(w2_body *body, const w2_vec2 *vertices, int32_t count,
                            const w2_fixture_props *props) noexcept {
    if (count < 3 || count > b2_maxPolygonVertices || count > 8) {
        return 0;
    }
    b2Vec2 points[8];
    for (int32_t i = 0; i < count; ++i) {
        points[i] = to_b2(vertices[i]);
    }
    b2PolygonShape shape;
    shape.Set(points, count);
    b2FixtureDef def = fixture_def(&shape, props);
    return as_body(body)->CreateFixture(&def) != nullptr;
}

int32_t w2_body_add_box(w2_body *body, float half_width, float half_height,
                        const w2_fixture_props *props) noexcept {
    b2PolygonShape shape;
    shape.SetAsBox(half_width, half_height);
    b2FixtureDef def = fixture_def(&shape, props);
    return as_body(body)->CreateFixture(&def) != nullptr;
}

int32_t w2_body_add_edge(w2_body *body, w2_vec2 v1, w2_vec2 v2,
                         const w2_fixture_props *props) noexcept {
    b2EdgeShape shape;
#ifdef W2_GYM_EXACT
    shape.Set(to_b2(v1), to_b2(v2));
#else
    shape.SetTwoSided(to_b2(v1), to_b2(v2));
#endif
    b2FixtureDef def = fixture_def(&shape, props);
    return as_body(body)->CreateFixture(&def) != nullptr;
}

void w2_body_set_mass_data(w2_body *body, const w2_mass_data *data) noexcept {
    b2MassData mass;
    mass.mass = data->mass;
    mass.center = to_b2(data->center);
    mass.I = data->inertia;
    as_body(body)->SetMassData(&mass);
}

w2_mass_data w2_body_get_mass_data(const w2_body *body) noexcept {
    b2MassData mass;
    as_body(body)->GetMassData(&mass);
    w2_mass_data out;
    out.mass = mass.mass;
    out.center = from_b2(mass.center);
    out.inertia = mass.I;
    return out;
}

void w2_body_apply_force_to_center(w2_body *body, w2_vec2 force, int32_t wake) noexcept {
    as_body(body)->ApplyForceToCenter(to_b2(force), wake != 0);
}

w2_body_state w2_body_get_state(const w2_body *body) noexcept {
    const b2Body *b = as_body(body);
    w2_body_state state;
    state.position = from_b2(b->GetPosition());
    state.angle = b->GetAngle();
    state.linear_velocity = from_b2(b->GetLinearVelocity());
    state.angular_velocity = b->GetAngularVelocity();
    return state;
}

int32_t w2_body_fixture_count(const w2_body *body) noexcept {
    int32_t count = 0;
    for (const b2Fixture *f = as_body(body)->GetFixtureList(); f != nullptr; f = f->GetNext()) {
        ++count;
    }
    return count;
}

int32_t w2_body_polygon_vertices(const w2_body *body, w2_vec2 *out, int32_t capacity) noexcept {
    for (const b2Fixture *f = as_body(body)->GetFixtureList(); f != nullptr; f = f->GetNext()) {
        if (f->GetType() != b2Shape::e_polygon) {
            continue;
        }
        const b2PolygonShape *shape = static_cast<const b2PolygonShape *>(f->GetShape());
        int32_t n = shape->m_count < capacity ? shape->m_count : capacity;
        for (int32_t i = 0; i < n; ++i) {
            out[i] = from_b2(shape->m_vertices[i]);
        }
        return n;
    }
    return 0;
}

w2_joint *w2_revolute_create(w2_world *world, const w2_revolute_def *def) noexcept {
    b2RevoluteJointDef joint_def;
    joint_def.bodyA = as_body(def->body_a);
    joint_def.bodyB = as_body(def->body_b);
    joint_def.localAnchorA = to_b2(def->local_anchor_a);
    joint_def.localAnchorB = to_b2(def->local_anchor_b);
    joint_def.referenceAngle = def->reference_angle;
    joint_def.enableLimit = def->enable_limit != 0;
    joint_def.lowerAngle = def->lower_angle;
    joint_def.upperAngle = def->upper_angle;
    joint_def.enableMotor = def->enable_motor != 0;
    joint_def.motorSpeed = def->motor_speed;
    joint_def.maxMotorTorque = def->max_motor_torque;
    joint_def.collideConnected = def->collide_connected != 0;
    return reinterpret_cast<w2_joint *>(world->world.CreateJoint(&joint_def));
}

void w2_joint_destroy(w2_world *world, w2_joint *joint) noexcept {
    world->world.DestroyJoint(reinterpret_cast<b2Joint *>(joint));
}

float w2_revolute_angle(const w2_joint *joint) noexcept { return as_revolute(joint)->GetJointAngle(); }
float w2_revolute_speed(const w2_joint *joint) noexcept { return as_revolute(joint)->GetJointSpeed(); }

void w2_revolute_set_motor_speed(w2_joint *joint, float speed) noexcept {
    as_revolute(joint)->SetMotorSpeed(speed);
}

void w2_revolute_set_max_motor_torque(w2_joint *joint, float torque) noexcept {
    as_revolute(joint)->SetMaxMotorTorque(torque);
}

}  // extern "C"
