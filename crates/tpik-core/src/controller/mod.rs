//! The kinematic control layer (the paper's KCL, section 3.5): a stack of tasks updated from
//! the measured state, solved into the velocity reference `y = [q̇; v]`.
//!
//! With the measured vehicle velocity given, the controller applies the arm-vehicle
//! coordination of the TRIDENT system (Casalino et al. 2012): the vehicle part of the first
//! solution is the reference for the vehicle's dynamic control; the stack is then solved
//! again for the arm alone, the vehicle velocity taken as measured (its columns moved to the
//! reference side), so that the arm compensates what the vehicle fails to track.

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use nalgebra::{Isometry3, SMatrix, SVector, UnitQuaternion, Vector6};

use crate::error::{Error, Result, check_pose};
use crate::hierarchy::{LevelReport, LevelRows, Params, Solver};
use crate::model::{Kinematics, Model};
use crate::scalar::Real;
use crate::tasks::{AnyTask, Context, Task, TaskState};
use crate::transition::Actions;

mod cooperative;

/// The largest number of tasks a controller holds.
pub const MAX_TASKS: usize = 32;
/// The largest number of actions (sets of levels) a controller switches between.
pub const MAX_ACTIONS: usize = 8;

/// The measured state the controller reads.
#[derive(Clone, Copy, Debug)]
pub struct Input<'a, T: Real> {
    /// Arm joint positions, in the model's joint order.
    pub q: &'a [T],
    /// The vehicle's pose in the world.
    pub vehicle: Isometry3<T>,
    /// The object's pose as last perceived.
    pub object: Isometry3<T>,
    /// The measured vehicle velocity (its frame, linear then angular): enables the
    /// arm-vehicle coordination.
    pub vehicle_velocity: Option<Vector6<T>>,
    /// Time in seconds (drives action transitions).
    pub time: T,
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<T: Real, const N: usize> {
    /// The velocity reference: arm joint rates then vehicle velocity.
    pub y: SVector<T, N>,
    /// The vehicle velocity the dynamic control layer is asked to track (`y`'s vehicle part
    /// of the first solve).
    pub vehicle_reference: Vector6<T>,
    /// Whether the arm part was recomputed with the measured vehicle velocity.
    pub coordinated: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct LevelSpec {
    equality: bool,
}

/// The controller for `N - 6` arm joints, `F` frames, up to `L` levels of up to `R` rows,
/// solved with a workspace for `S` active rows per level (`S ≥ N`; a level with more active
/// rows than `S` is named in an error). The default 32 fits every stack the loaders build;
/// a stack sized exactly (the firmware's) takes `max(N, R)`.
#[derive(Debug)]
pub struct Controller<
    T: Real,
    const N: usize,
    const F: usize,
    const L: usize = 12,
    const R: usize = 16,
    const S: usize = 32,
> {
    model: Model<T, N, F>,
    kinematics: Kinematics<T, N, F>,
    levels: [LevelSpec; L],
    level_count: usize,
    tasks: [Option<(AnyTask<T, N>, usize)>; MAX_TASKS],
    task_count: usize,
    states: [TaskState<T>; MAX_TASKS],
    rows: [LevelRows<T, N, R>; L],
    weights: SVector<T, N>,
    actuated: [bool; 6],
    solver: Solver<T, N, 16, S>,
    actions: Option<Actions<T, MAX_ACTIONS>>,
    /// Each level's transition ramp at the last [`prepare`](Self::prepare).
    ramps: [T; L],
    /// The object level of the last [`local`](Self::local) solve, which
    /// [`constrained`](Self::constrained) continues.
    local_level: Option<usize>,
    /// The held object's orientation (world) at the last [`local`](Self::local) solve: the
    /// frame its velocities are exchanged in.
    object_rotation: UnitQuaternion<T>,
    output: Output<T, N>,
}

impl<T: Real, const N: usize, const F: usize, const L: usize, const R: usize, const S: usize>
    Controller<T, N, F, L, R, S>
{
    /// A controller with no levels, minimizing `‖v‖` last (eq. 24).
    pub fn new(model: Model<T, N, F>, params: Params<T>) -> Result<Self> {
        let (weights, idle) = Self::preflight(&model)?;
        Ok(Self {
            model,
            kinematics: Kinematics::new(),
            levels: [LevelSpec { equality: false }; L],
            level_count: 0,
            tasks: [None; MAX_TASKS],
            task_count: 0,
            states: [idle; MAX_TASKS],
            rows: core::array::from_fn(|_| LevelRows::new()),
            weights,
            actuated: [true; 6],
            solver: Solver::new(params),
            actions: None,
            ramps: [T::one(); L],
            local_level: None,
            object_rotation: UnitQuaternion::identity(),
            output: Output {
                y: SVector::zeros(),
                vehicle_reference: Vector6::zeros(),
                coordinated: false,
            },
        })
    }

    /// What both constructors check and start from: the model complete, the level count
    /// within the solver's reports; eq. (24)'s weights on the vehicle, the idle task state.
    fn preflight(model: &Model<T, N, F>) -> Result<(SVector<T, N>, TaskState<T>)> {
        model.complete()?;
        if L + 1 > 16 {
            return Err(Error::Capacity {
                what: "levels (the solver records 16, the least-priority one included)",
                capacity: 15,
            });
        }
        let mut weights = SVector::<T, N>::zeros();
        for i in N - 6..N {
            weights[i] = T::one();
        }
        let idle = TaskState {
            value: T::zero(),
            activation: T::zero(),
        };
        Ok((weights, idle))
    }

    /// [`new`](Self::new) built in place in `slot` (a `static`'s, say), field by field, so
    /// that no controller-sized temporary passes through the stack: what a microcontroller
    /// needs at start-up (the firmware's construction stack fell from 32 kB to a few).
    pub fn new_in(
        slot: &mut MaybeUninit<Self>,
        model: Model<T, N, F>,
        params: Params<T>,
    ) -> Result<&mut Self> {
        let (weights, idle) = Self::preflight(&model)?;
        // a field added to `Self` and not written below stops this from compiling
        let _every_field = |c: &Self| {
            let Self {
                model: _,
                kinematics: _,
                levels: _,
                level_count: _,
                tasks: _,
                task_count: _,
                states: _,
                rows: _,
                weights: _,
                actuated: _,
                solver: _,
                actions: _,
                ramps: _,
                local_level: _,
                object_rotation: _,
                output: _,
            } = c;
        };
        let p = slot.as_mut_ptr();
        // SAFETY: `p` comes from a `MaybeUninit<Self>`, so it is valid for writes and aligned;
        // every field of `Self` is written exactly once below through `addr_of_mut!` (no
        // reference to uninitialized memory is formed, arrays element by element), and only
        // then is the slot assumed initialized.
        unsafe {
            addr_of_mut!((*p).model).write(model);
            addr_of_mut!((*p).kinematics).write(Kinematics::new());
            addr_of_mut!((*p).levels).write([LevelSpec { equality: false }; L]);
            addr_of_mut!((*p).level_count).write(0);
            let tasks = addr_of_mut!((*p).tasks).cast::<Option<(AnyTask<T, N>, usize)>>();
            for i in 0..MAX_TASKS {
                tasks.add(i).write(None);
            }
            addr_of_mut!((*p).task_count).write(0);
            addr_of_mut!((*p).states).write([idle; MAX_TASKS]);
            let rows = addr_of_mut!((*p).rows).cast::<LevelRows<T, N, R>>();
            for i in 0..L {
                rows.add(i).write(LevelRows::new());
            }
            addr_of_mut!((*p).weights).write(weights);
            addr_of_mut!((*p).actuated).write([true; 6]);
            Solver::init_at(addr_of_mut!((*p).solver), params);
            addr_of_mut!((*p).actions).write(None);
            addr_of_mut!((*p).ramps).write([T::one(); L]);
            addr_of_mut!((*p).local_level).write(None);
            addr_of_mut!((*p).object_rotation).write(UnitQuaternion::identity());
            addr_of_mut!((*p).output).write(Output {
                y: SVector::zeros(),
                vehicle_reference: Vector6::zeros(),
                coordinated: false,
            });
            Ok(slot.assume_init_mut())
        }
    }

    /// The model.
    pub fn model(&self) -> &Model<T, N, F> {
        &self.model
    }

    /// The kinematics of the last step.
    pub fn kinematics(&self) -> &Kinematics<T, N, F> {
        &self.kinematics
    }

    /// Adds a level below the others (an equality level solves its rows with one activation,
    /// eq. 22) and returns its index.
    pub fn add_level(&mut self, equality: bool) -> Result<usize> {
        if self.level_count >= L {
            return Err(Error::Capacity {
                what: "levels",
                capacity: L,
            });
        }
        self.levels[self.level_count] = LevelSpec { equality };
        self.level_count += 1;
        Ok(self.level_count - 1)
    }

    /// Adds a task to a level and returns its index.
    pub fn add_task(&mut self, level: usize, task: AnyTask<T, N>) -> Result<usize> {
        if level >= self.level_count {
            return Err(Error::InvalidParameter {
                name: "level",
                value: level as f64,
                expected: "a level added before",
            });
        }
        if self.task_count >= MAX_TASKS {
            return Err(Error::Capacity {
                what: "tasks",
                capacity: MAX_TASKS,
            });
        }
        let rows: usize = self.tasks[..self.task_count]
            .iter()
            .flatten()
            .filter(|(_, l)| *l == level)
            .map(|(t, _)| Task::<T, N, F>::rows(t))
            .sum::<usize>()
            + Task::<T, N, F>::rows(&task);
        if rows > R {
            return Err(Error::Capacity {
                what: "rows in one level",
                capacity: R,
            });
        }
        self.tasks[self.task_count] = Some((task, level));
        self.task_count += 1;
        Ok(self.task_count - 1)
    }

    /// Task `i`, to change its goal between steps.
    pub fn task_mut(&mut self, i: usize) -> Option<&mut AnyTask<T, N>> {
        self.tasks.get_mut(i)?.as_mut().map(|(t, _)| t)
    }

    /// The number of tasks.
    pub fn task_count(&self) -> usize {
        self.task_count
    }

    /// Task `i`'s level.
    pub fn task_level(&self, i: usize) -> Option<usize> {
        self.tasks.get(i)?.as_ref().map(|(_, l)| *l)
    }

    /// What task `i` reported at the last step.
    pub fn task_state(&self, i: usize) -> Option<&TaskState<T>> {
        (i < self.task_count).then(|| &self.states[i])
    }

    /// The weights of the least-priority level, `min ‖diag(w) y‖²` (default: the vehicle
    /// velocities only, eq. 24).
    pub fn set_least_priority(&mut self, weights: SVector<T, N>) {
        self.weights = weights;
    }

    /// Which of the vehicle's six velocities (`[surge, sway, heave, roll, pitch, yaw]`, its
    /// frame) its dynamic layer can produce. The others are never asked for: their columns
    /// are removed from every task, so `y` is zero there, and with the arm-vehicle
    /// coordination their measured values still reach the arm's solution. The Girona 500,
    /// passively stable in roll, cannot roll.
    pub fn set_actuated_vehicle_velocities(&mut self, actuated: [bool; 6]) {
        self.actuated = actuated;
    }

    /// Per-component bounds on `y` (see [`Solver::set_bounds`]).
    pub fn set_bounds(
        &mut self,
        lower: &SVector<T, N>,
        upper: &SVector<T, N>,
        floor: T,
    ) -> Result<()> {
        self.solver.set_bounds(lower, upper, floor)
    }

    /// Actions: one to [`MAX_ACTIONS`] sets of levels (bit masks, see
    /// [`crate::transition::levels`]) the mission switches between with smooth transitions
    /// over `duration` seconds. Without actions every level is always active. The levels of
    /// every action (no action names them or, with two actions or more, every one does) are
    /// the safety levels: never faded. Unless [`Self::set_action`] chose one, the first
    /// action is fully active from the first step; [`Self::set_action`] fades its own levels
    /// in.
    pub fn set_actions(&mut self, members: &[u64], duration: T) -> Result<()> {
        self.actions = Some(Actions::new(members, duration)?);
        Ok(())
    }

    /// Switches to action `action` at time `now`: the levels entering it fade in, those
    /// leaving it fade out, the safety levels stay at 1 (the first switch fades in the
    /// action's own levels only).
    pub fn set_action(&mut self, action: usize, now: T) -> Result<()> {
        match self.actions.as_mut() {
            Some(a) => a.set(action, now, true),
            None => Err(Error::InvalidParameter {
                name: "action",
                value: action as f64,
                expected: "actions defined with set_actions first",
            }),
        }
    }

    /// The solver's reports of the last solve.
    pub fn reports(&self) -> &[LevelReport<T>] {
        self.solver.reports()
    }

    /// Every task's rows from `input` (the kinematics updated, the unactuated vehicle
    /// columns removed) and each level's transition ramp: what a solve reads.
    fn prepare(&mut self, input: &Input<'_, T>) -> Result<[T; L]> {
        self.kinematics
            .update(&self.model, input.q, &input.vehicle)?;
        check_pose("object", &input.object)?;
        let ctx = Context {
            model: &self.model,
            kinematics: &self.kinematics,
            object: &input.object,
        };
        for rows in self.rows.iter_mut().take(self.level_count) {
            rows.clear();
        }
        for (i, entry) in self.tasks.iter().enumerate().take(self.task_count) {
            if let Some((task, level)) = entry {
                self.states[i] = task
                    .write(&ctx, &mut self.rows[*level])
                    .map_err(|e| match e {
                        Error::TaskOutput {
                            input, row, col, ..
                        } => Error::TaskOutput {
                            task: Some(i),
                            input,
                            row,
                            col,
                        },
                        other => other,
                    })?;
            }
        }
        let v0 = N - 6;
        if self.actuated.iter().any(|a| !a) {
            for rows in self.rows.iter_mut().take(self.level_count) {
                for r in 0..rows.len {
                    for (i, a) in self.actuated.iter().enumerate() {
                        if !a {
                            rows.jt[(v0 + i, r)] = T::zero();
                        }
                    }
                }
            }
        }
        let mut ramps = [T::one(); L];
        if let Some(actions) = self.actions.as_mut()
            && actions.current().is_none()
        {
            // no action chosen yet: the first is active from the first step, safety included
            actions.set(0, input.time, false)?;
        }
        if let Some(actions) = &self.actions {
            for (l, r) in ramps.iter_mut().enumerate().take(self.level_count) {
                *r = actions.ramp(l, input.time)?;
            }
        }
        Ok(ramps)
    }

    /// One control step: every task updated from `input`, the stack solved.
    pub fn step(&mut self, input: &Input<'_, T>) -> Result<&Output<T, N>> {
        self.ramps = self.prepare(input)?;
        self.local_level = None;
        let order: [usize; L] = core::array::from_fn(|i| i);
        self.finish(input.vehicle_velocity, &order[..self.level_count])
    }

    /// Solves the levels in `order` (indices into the stack) from the rows [`prepare`]
    /// wrote: `y`, then, with the measured vehicle velocity given, the arm's part again
    /// with the vehicle's columns moved to the reference side.
    ///
    /// [`prepare`]: Self::prepare
    fn finish(
        &mut self,
        vehicle_velocity: Option<Vector6<T>>,
        order: &[usize],
    ) -> Result<&Output<T, N>> {
        let v0 = N - 6;
        let mut y = solve(
            &mut self.solver,
            0,
            &self.levels[..self.level_count],
            &self.rows[..self.level_count],
            &self.ramps,
            order,
            Some(&self.weights),
            None,
        )?;
        // their columns are zero, so these are rounding residues (1e-18): make them exact
        for (i, a) in self.actuated.iter().enumerate() {
            if !a {
                y[v0 + i] = T::zero();
            }
        }
        let mut output = Output {
            y,
            vehicle_reference: Vector6::from_fn(|i, _| y[v0 + i]),
            coordinated: false,
        };
        if let Some(v) = vehicle_velocity {
            if !v.iter().all(|x| x.finite()) {
                return Err(Error::NonFinite {
                    level: None,
                    input: crate::error::Input::Value,
                    row: 0,
                    col: 0,
                });
            }
            // the vehicle velocity is given: move its columns to the reference side
            for rows in self.rows.iter_mut().take(self.level_count) {
                for r in 0..rows.len {
                    let mut jv = T::zero();
                    for i in 0..6 {
                        jv += rows.jt[(v0 + i, r)] * v[i];
                        rows.jt[(v0 + i, r)] = T::zero();
                    }
                    rows.x[r] -= jv;
                }
            }
            let mut arm_weights = self.weights;
            for i in v0..N {
                arm_weights[i] = T::zero();
            }
            let y2 = solve(
                &mut self.solver,
                1,
                &self.levels[..self.level_count],
                &self.rows[..self.level_count],
                &self.ramps,
                order,
                Some(&arm_weights),
                None,
            )?;
            for i in 0..v0 {
                output.y[i] = y2[i];
            }
            output.coordinated = true;
        }
        self.output = output;
        Ok(&self.output)
    }

    /// The output of the last step.
    pub fn output(&self) -> &Output<T, N> {
        &self.output
    }
}

/// Solves the levels in `order` (with their transition ramps) and the least-priority level,
/// as the step's `pass` (0, or 1 for the coordination's second solve: [`Solver::reset_as`]);
/// `capture = (k, q)` writes into `q` the projector `Q` the levels before position `k` of
/// `order` leave; without `weights` there is no least-priority level.
#[allow(clippy::too_many_arguments)]
fn solve<T: Real, const N: usize, const R: usize, const S: usize>(
    solver: &mut Solver<T, N, 16, S>,
    pass: usize,
    levels: &[LevelSpec],
    rows: &[LevelRows<T, N, R>],
    ramps: &[T],
    order: &[usize],
    weights: Option<&SVector<T, N>>,
    mut capture: Option<(usize, &mut SMatrix<T, N, N>)>,
) -> Result<SVector<T, N>> {
    solver.reset_as(pass);
    for (k, &l) in order.iter().enumerate() {
        if let Some((at, q)) = capture.as_mut()
            && *at == k
        {
            **q = solver.projector();
        }
        let (spec, rows, ramp) = (&levels[l], &rows[l], ramps[l]);
        if spec.equality {
            solver.equality_rows(rows, ramp)?;
        } else if ramp == T::one() {
            solver.level_rows(rows)?;
        } else {
            let mut scaled = rows.clone();
            scaled.scale_activations(ramp);
            solver.level_rows(&scaled)?;
        }
    }
    if let Some(w) = weights {
        solver.least_priority(w)?;
    }
    solver.finish()
}
