//! The handle table behind [`super::World`]: raw Box2D pointers named by generation-checked
//! handles.
//!
//! Every slot counts how often it has been vacated; a handle carries the count it was issued
//! with, so once its slot is vacated (and perhaps reused) the handle no longer matches and is
//! refused. Handles also carry the id of the world that issued them, so one world refuses
//! another's handles even where index and generation happen to agree.

use std::marker::PhantomData;
use std::ptr::NonNull;

use super::types::{BodyId, JointId, PhysicsError, Result};

/// What a handle is made of: the issuing world, a slot index and that slot's generation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Key {
    pub(super) world: u32,
    pub(super) index: u32,
    pub(super) generation: u32,
}

/// A typed handle into a [`Slots`] table, so body and joint handles cannot be mixed up.
pub(super) trait Handle: Copy {
    /// What the handle names, for [`PhysicsError::StaleHandle`].
    const KIND: &'static str;
    fn from_key(key: Key) -> Self;
    fn key(self) -> Key;
}

struct Slot<P, T> {
    /// Bumped each time the slot is vacated, which retires every handle issued for it.
    generation: u32,
    /// The live Box2D object and what the world tracks beside it; `None` while vacant.
    occupant: Option<(NonNull<P>, T)>,
}

/// Box2D objects of type `P` of one world, each with bookkeeping `T`, named by handles `H`.
pub(super) struct Slots<H, P, T> {
    world: u32,
    slots: Vec<Slot<P, T>>,
    /// Vacant slots, reused last-vacated first.
    free: Vec<u32>,
    handle: PhantomData<fn() -> H>,
}

impl<H: Handle, P, T> Slots<H, P, T> {
    pub(super) fn new(world: u32) -> Self {
        Slots {
            world,
            slots: Vec::new(),
            free: Vec::new(),
            handle: PhantomData,
        }
    }

    /// The slot index the next [`Slots::insert`] fills, for Box2D user data set before the
    /// object exists.
    pub(super) fn next_index(&self) -> u32 {
        match self.free.last() {
            Some(&index) => index,
            None => self.slots.len() as u32,
        }
    }

    pub(super) fn insert(&mut self, raw: NonNull<P>, data: T) -> H {
        let index = match self.free.pop() {
            Some(index) => index,
            None => {
                self.slots.push(Slot {
                    generation: 0,
                    occupant: None,
                });
                (self.slots.len() - 1) as u32
            }
        };
        let slot = &mut self.slots[index as usize];
        slot.occupant = Some((raw, data));
        H::from_key(Key {
            world: self.world,
            index,
            generation: slot.generation,
        })
    }

    /// The object `handle` names, unless it is stale or from another world.
    pub(super) fn get(&self, handle: H) -> Result<NonNull<P>> {
        self.live(handle).map(|(raw, _)| *raw)
    }

    /// Vacates the slot `handle` names and hands back its pointer (now the caller's to destroy)
    /// and bookkeeping; the handle, and every copy of it, is stale from here on.
    pub(super) fn remove(&mut self, handle: H) -> Result<(NonNull<P>, T)> {
        self.live(handle)?;
        let index = handle.key().index;
        let slot = &mut self.slots[index as usize];
        let occupant = slot.occupant.take().expect("a live slot is occupied");
        slot.generation = slot.generation.wrapping_add(1);
        self.free.push(index);
        Ok(occupant)
    }

    /// The handle for whatever now occupies `index`; out of range, one that is always stale.
    pub(super) fn handle_at(&self, index: u32) -> H {
        let generation = self
            .slots
            .get(index as usize)
            .map_or(u32::MAX, |slot| slot.generation);
        H::from_key(Key {
            world: self.world,
            index,
            generation,
        })
    }

    /// The bookkeeping of the object at `index`, if the slot is occupied.
    pub(super) fn data_mut(&mut self, index: u32) -> Option<&mut T> {
        let slot = self.slots.get_mut(index as usize)?;
        slot.occupant.as_mut().map(|(_, data)| data)
    }

    fn live(&self, handle: H) -> Result<&(NonNull<P>, T)> {
        let key = handle.key();
        match self.slots.get(key.index as usize) {
            Some(Slot {
                generation,
                occupant: Some(occupant),
            }) if key.world == self.world && *generation == key.generation => Ok(occupant),
            _ => Err(PhysicsError::StaleHandle {
                kind: H::KIND,
                index: key.index,
                generation: key.generation,
            }),
        }
    }
}

/// Both handles ([`BodyId`], [`JointId`]) are a slot [`Key`] under their own name, so bodies
/// and joints cannot be mixed up.
macro_rules! impl_handle {
    ($handle:ident, $kind:literal) => {
        impl Handle for $handle {
            const KIND: &'static str = $kind;
            fn from_key(key: Key) -> Self {
                $handle {
                    world: key.world,
                    index: key.index,
                    generation: key.generation,
                }
            }
            fn key(self) -> Key {
                Key {
                    world: self.world,
                    index: self.index,
                    generation: self.generation,
                }
            }
        }
    };
}

impl_handle!(BodyId, "body");
impl_handle!(JointId, "joint");
