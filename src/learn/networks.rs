//! The study's four networks (appendix listings 8.3, 8.4, 8.10, 8.11), with PyTorch's
//! parameter names, and the two traits the actor-critic core drives them through.

use ndarray::{s, Array2, ArrayView2, Axis, Zip};

use crate::nn::init::{slot1_constant, slot2_uniform, torch_linear_default, xavier_normal};
use crate::nn::layers::Relu;
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::state_dict::{load_state_dict, state_dict, Match};
use crate::nn::{BatchNorm1d, Layer, Linear, Mode, Params, Real, RowBuf, Sequential};
use crate::rng::Pcg64;

/// What every network offers beside its forward pass: its parameters, its batch-norm
/// buffers, and PyTorch-named state dicts of both.
pub trait Network<T: Real>: Clone + Send {
    fn params(&self) -> &Params<T>;
    fn params_mut(&mut self) -> &mut Params<T>;
    fn batch_norms(&self) -> Vec<&BatchNorm1d<T>>;
    fn batch_norms_mut(&mut self) -> Vec<&mut BatchNorm1d<T>>;

    fn state_dict(&self) -> Vec<TensorData> {
        state_dict(self.params(), &self.batch_norms())
    }

    /// All or nothing: on error the network is unchanged.
    fn load_state_dict(
        &mut self,
        file: &Loaded,
        prefix: &str,
        matching: Match,
    ) -> Result<(), SerializeError> {
        let mut copy = self.clone();
        let mut params = self.params().clone();
        let mut bns = copy.batch_norms_mut();
        load_state_dict(&mut params, &mut bns, file, prefix, matching)?;
        drop(bns);
        *copy.params_mut() = params;
        *self = copy;
        Ok(())
    }
}

/// A deterministic policy network `obs -> action`.
pub trait ActorNet<T: Real>: Network<T> {
    fn forward(&mut self, obs: ArrayView2<T>, mode: Mode) -> ArrayView2<'_, T>;
    /// Parameter gradients (overwritten) of the last forward, given dL/daction.
    fn backward(&mut self, obs: ArrayView2<T>, d_action: ArrayView2<T>);

    /// The deterministic action for one observation (eval mode: batch-norm's running
    /// statistics), through `input`, a one-row matrix the caller keeps so that acting
    /// allocates nothing.
    fn act_one(&mut self, input: &mut Array2<T>, obs: &[T], action: &mut [T]) {
        input
            .row_mut(0)
            .as_slice_mut()
            .expect("row-major")
            .copy_from_slice(obs);
        let out = self.forward(input.view(), Mode::Eval);
        for (a, o) in action.iter_mut().zip(out.row(0)) {
            *a = *o;
        }
    }
}

/// A Q network `(obs, action) -> Q` with one or two heads (TD3's twin critics).
pub trait CriticNet<T: Real>: Network<T> {
    fn heads(&self) -> usize;
    /// Every head; read them with [`CriticNet::q`].
    fn forward(&mut self, obs: ArrayView2<T>, action: ArrayView2<T>, mode: Mode);
    fn q(&self, head: usize) -> ArrayView2<'_, T>;
    /// Parameter gradients (overwritten) of the last [`CriticNet::forward`], given dL/dQ per head.
    fn backward(&mut self, obs: ArrayView2<T>, action: ArrayView2<T>, d_q: &[ArrayView2<T>]);
    /// The first head alone (TD3's actor loss uses Q1).
    fn forward_q1(
        &mut self,
        obs: ArrayView2<T>,
        action: ArrayView2<T>,
        mode: Mode,
    ) -> ArrayView2<'_, T>;
    /// dQ1/daction scaled by `d_q`, after [`CriticNet::forward_q1`]; no parameter gradients.
    fn action_grad_q1(
        &mut self,
        obs: ArrayView2<T>,
        action: ArrayView2<T>,
        d_q: ArrayView2<T>,
    ) -> ArrayView2<'_, T>;
}

/// `Network` for a struct with a `params` field, given how to list its batch-norms.
macro_rules! network {
    ($ty:ident, |$s:ident| $bns:expr, |$m:ident| $bns_mut:expr) => {
        impl<T: Real> Network<T> for $ty<T> {
            fn params(&self) -> &Params<T> {
                &self.params
            }
            fn params_mut(&mut self) -> &mut Params<T> {
                &mut self.params
            }
            fn batch_norms(&self) -> Vec<&BatchNorm1d<T>> {
                let $s = self;
                $bns
            }
            fn batch_norms_mut(&mut self) -> Vec<&mut BatchNorm1d<T>> {
                let $m = self;
                $bns_mut
            }
        }
    };
}

network!(SequentialActor, |s| s.net.batch_norms().collect(), |m| m
    .net
    .batch_norms_mut()
    .collect());
network!(TwinCritic, |_s| Vec::new(), |_m| Vec::new());
network!(DdpgCritic, |s| vec![&s.bn1], |m| vec![&mut m.bn1]);

fn linear(
    layer: &Layer<impl Real>,
) -> Option<(crate::nn::params::Slot2, crate::nn::params::Slot1)> {
    match layer {
        Layer::Linear(l) => Some((l.weight, l.bias)),
        _ => None,
    }
}

/// Both study actors are one layer stack over their parameters; they differ in layers and
/// initialisation, so each has its own constructor.
#[derive(Debug, Clone)]
pub struct SequentialActor<T> {
    params: Params<T>,
    net: Sequential<T>,
}

impl<T: Real> SequentialActor<T> {
    /// TD3 actor: `obs -> 256 -> ReLU -> 256 -> ReLU -> action -> tanh` (modules fc1, fc2, mu).
    /// Xavier-normal weights, biases 0.01 (the listing's `init_weights`); max_action is 1.
    pub fn td3(obs: usize, act: usize, hidden: [usize; 2], rng: &mut Pcg64) -> SequentialActor<T> {
        let mut params = Params::new();
        let net = Sequential::new(vec![
            Layer::linear(&mut params, "fc1", obs, hidden[0]),
            Layer::relu(),
            Layer::linear(&mut params, "fc2", hidden[0], hidden[1]),
            Layer::relu(),
            Layer::linear(&mut params, "mu", hidden[1], act),
            Layer::tanh(),
        ]);
        for (w, b) in net.layers.iter().filter_map(linear) {
            xavier_normal(&mut params, w, rng);
            slot1_constant(&mut params, b, 0.01);
        }
        SequentialActor { params, net }
    }
    /// DDPG actor (listing 8.3): `obs -> fc1 600 -> bn1 -> ReLU -> fc2 300 -> bn2 -> ReLU ->
    /// fc3 -> tanh`. PyTorch's default init, then fc2.weight U(+-1.5e-3), fc3.weight U(+-3e-3).
    pub fn ddpg(obs: usize, act: usize, hidden: [usize; 2], rng: &mut Pcg64) -> SequentialActor<T> {
        let mut params = Params::new();
        let fc1 = Linear::new(&mut params, "fc1", obs, hidden[0]);
        let fc2 = Linear::new(&mut params, "fc2", hidden[0], hidden[1]);
        let fc3 = Linear::new(&mut params, "fc3", hidden[1], act);
        let bn1 = BatchNorm1d::new(&mut params, "bn1", hidden[0]);
        let bn2 = BatchNorm1d::new(&mut params, "bn2", hidden[1]);
        for l in [&fc1, &fc2, &fc3] {
            torch_linear_default(&mut params, l.weight, l.bias, rng);
        }
        slot2_uniform(&mut params, fc2.weight, -1.5e-3, 1.5e-3, rng);
        slot2_uniform(&mut params, fc3.weight, -3e-3, 3e-3, rng);
        let net = Sequential::new(vec![
            Layer::Linear(fc1),
            Layer::BatchNorm(Box::new(bn1)),
            Layer::relu(),
            Layer::Linear(fc2),
            Layer::BatchNorm(Box::new(bn2)),
            Layer::relu(),
            Layer::Linear(fc3),
            Layer::tanh(),
        ]);
        SequentialActor { params, net }
    }
}

impl<T: Real> ActorNet<T> for SequentialActor<T> {
    fn forward(&mut self, obs: ArrayView2<T>, mode: Mode) -> ArrayView2<'_, T> {
        self.net.forward(self.params.values(), obs, mode)
    }
    fn backward(&mut self, obs: ArrayView2<T>, d_action: ArrayView2<T>) {
        let (values, grads) = self.params.split();
        self.net.backward(values, Some(grads), obs, d_action, false);
    }
}

/// A twin critic, two Q heads on `cat(obs, action)`, each Linear -> ReLU -> Linear -> ReLU
/// -> Linear: TD3's (`new`: Q1 = l1 .. l3, Q2 = l4 .. l6, the listing's names and init) and
/// SAC's (`soft_q`: CleanRL's `qf1` and `qf2`).
#[derive(Debug, Clone)]
pub struct TwinCritic<T> {
    params: Params<T>,
    q1: Sequential<T>,
    q2: Sequential<T>,
    obs_dim: usize,
    input: RowBuf<T>,
    /// d/daction through one head per row (SAC's actor learns through the smaller one).
    d_action: RowBuf<T>,
    /// Each head's rows and their output gradients, for [`TwinCritic::action_grad_by_head`].
    rows: [Vec<usize>; 2],
    d_rows: RowBuf<T>,
}

impl<T: Real> TwinCritic<T> {
    /// The study's TD3 critic: heads `l1`-`l3` and `l4`-`l6`, Xavier-normal weights and
    /// biases of 0.01 (listing 8.11).
    pub fn new(obs: usize, act: usize, hidden: [usize; 2], rng: &mut Pcg64) -> TwinCritic<T> {
        let mut critic =
            TwinCritic::with_names(obs, act, hidden, [["l1", "l2", "l3"], ["l4", "l5", "l6"]]);
        for (w, b) in critic
            .q1
            .layers
            .iter()
            .chain(critic.q2.layers.iter())
            .filter_map(linear)
        {
            xavier_normal(&mut critic.params, w, rng);
            slot1_constant(&mut critic.params, b, 0.01);
        }
        critic
    }

    /// CleanRL's twin soft Q-networks (`SoftQNetwork` as `qf1` and `qf2`: `qf1.fc1`-`qf1.fc3`,
    /// `qf2.fc1`-`qf2.fc3`), each Linear initialised as PyTorch's default, `qf1` first.
    pub fn soft_q(obs: usize, act: usize, hidden: [usize; 2], rng: &mut Pcg64) -> TwinCritic<T> {
        let mut critic = TwinCritic::with_names(
            obs,
            act,
            hidden,
            [
                ["qf1.fc1", "qf1.fc2", "qf1.fc3"],
                ["qf2.fc1", "qf2.fc2", "qf2.fc3"],
            ],
        );
        for (w, b) in critic
            .q1
            .layers
            .iter()
            .chain(critic.q2.layers.iter())
            .filter_map(linear)
        {
            torch_linear_default(&mut critic.params, w, b, rng);
        }
        critic
    }

    fn with_names(
        obs: usize,
        act: usize,
        hidden: [usize; 2],
        names: [[&str; 3]; 2],
    ) -> TwinCritic<T> {
        let mut params = Params::new();
        let head = |names: [&str; 3], params: &mut Params<T>| {
            Sequential::new(vec![
                Layer::linear(params, names[0], obs + act, hidden[0]),
                Layer::relu(),
                Layer::linear(params, names[1], hidden[0], hidden[1]),
                Layer::relu(),
                Layer::linear(params, names[2], hidden[1], 1),
            ])
        };
        let q1 = head(names[0], &mut params);
        let q2 = head(names[1], &mut params);
        TwinCritic {
            params,
            q1,
            q2,
            obs_dim: obs,
            input: RowBuf::default(),
            d_action: RowBuf::default(),
            rows: [Vec::new(), Vec::new()],
            d_rows: RowBuf::default(),
        }
    }

    /// After a [`CriticNet::forward`]: `d(sum_r d_q[r] Q_{heads[r]}(s_r, a_r))/da`, each row's
    /// gradient through the one head `heads[r]` (0 or 1) names (SAC's actor learns through
    /// the smaller head of each row); no parameter gradients.
    ///
    /// Each head runs backward on its own rows only, half the work of running both on the
    /// whole batch with the other head's rows zero, and the same bits: a row of a product
    /// does not depend on the others, and a zero row's gradient is +0 exactly (for finite
    /// weights), so the dense sum `g1 + g2` was `g + 0` on every row, which is what is stored.
    pub fn action_grad_by_head(
        &mut self,
        heads: &[usize],
        d_q: ArrayView2<T>,
    ) -> ArrayView2<'_, T> {
        let TwinCritic {
            params,
            q1,
            q2,
            obs_dim,
            input,
            d_action,
            rows,
            d_rows,
        } = self;
        assert_eq!(heads.len(), d_q.nrows(), "one head per row");
        assert!(
            heads.iter().all(|&h| h < 2),
            "a twin critic's heads are 0 and 1"
        );
        let values = params.values();
        let mut out = d_action.prepare(heads.len(), input.view().ncols() - *obs_dim);
        for (h, head) in [q1, q2].into_iter().enumerate() {
            let rows = &mut rows[h];
            rows.clear();
            // Room for the whole batch, so that no later split of the rows allocates.
            rows.reserve(heads.len());
            rows.extend((0..heads.len()).filter(|&r| heads[r] == h));
            let mut d = d_rows.prepare_within(rows.len(), heads.len(), 1);
            for (d, &r) in d.iter_mut().zip(rows.iter()) {
                *d = d_q[[r, 0]];
            }
            let actions = *obs_dim..input.view().ncols();
            let g = head.input_grad_of_rows(values, rows, d_rows.view(), actions);
            for (g, &r) in g.axis_iter(Axis(0)).zip(rows.iter()) {
                Zip::from(out.row_mut(r))
                    .and(&g)
                    .for_each(|o, &g| *o = g + T::zero());
            }
        }
        d_action.view()
    }

    fn concat(&mut self, obs: ArrayView2<T>, action: ArrayView2<T>) {
        let mut input = self
            .input
            .prepare(obs.nrows(), obs.ncols() + action.ncols());
        input.slice_mut(s![.., ..obs.ncols()]).assign(&obs);
        input.slice_mut(s![.., obs.ncols()..]).assign(&action);
    }
}

impl<T: Real> CriticNet<T> for TwinCritic<T> {
    fn heads(&self) -> usize {
        2
    }
    fn forward(&mut self, obs: ArrayView2<T>, action: ArrayView2<T>, mode: Mode) {
        self.concat(obs, action);
        let input = self.input.view();
        self.q1.forward(self.params.values(), input, mode);
        self.q2.forward(self.params.values(), input, mode);
    }
    fn q(&self, head: usize) -> ArrayView2<'_, T> {
        match head {
            0 => self.q1.output(),
            _ => self.q2.output(),
        }
    }
    fn backward(&mut self, _obs: ArrayView2<T>, _action: ArrayView2<T>, d_q: &[ArrayView2<T>]) {
        let input = self.input.view();
        let (values, grads) = self.params.split();
        self.q1
            .backward(values, Some(&mut *grads), input, d_q[0], false);
        self.q2.backward(values, Some(grads), input, d_q[1], false);
    }
    fn forward_q1(
        &mut self,
        obs: ArrayView2<T>,
        action: ArrayView2<T>,
        mode: Mode,
    ) -> ArrayView2<'_, T> {
        self.concat(obs, action);
        self.q1
            .forward(self.params.values(), self.input.view(), mode)
    }
    fn action_grad_q1(
        &mut self,
        _obs: ArrayView2<T>,
        _action: ArrayView2<T>,
        d_q: ArrayView2<T>,
    ) -> ArrayView2<'_, T> {
        // Every row, the action's input columns only (the same sums as the whole backward).
        let rows = &mut self.rows[0];
        rows.clear();
        rows.extend(0..d_q.nrows());
        let actions = self.obs_dim..self.input.view().ncols();
        self.q1
            .input_grad_of_rows(self.params.values(), rows, d_q, actions)
    }
}

/// DDPG critic (listing 8.4): state path fcs1 600 -> bn1 -> ReLU -> fcs2 300, action path
/// fca1 300, summed, ReLU, fc1 -> Q. PyTorch's default init, then fcs2.weight U(+-1.5e-3)
/// and fc1.weight U(+-3e-3).
#[derive(Debug, Clone)]
pub struct DdpgCritic<T> {
    params: Params<T>,
    fcs1: Linear<T>,
    bn1: BatchNorm1d<T>,
    relu1: Relu<T>,
    fcs2: Linear<T>,
    fca1: Linear<T>,
    sum: RowBuf<T>,
    relu2: Relu<T>,
    fc1: Linear<T>,
}

impl<T: Real> DdpgCritic<T> {
    pub fn new(obs: usize, act: usize, hidden: [usize; 2], rng: &mut Pcg64) -> DdpgCritic<T> {
        let mut params = Params::new();
        let fcs1 = Linear::new(&mut params, "fcs1", obs, hidden[0]);
        let fcs2 = Linear::new(&mut params, "fcs2", hidden[0], hidden[1]);
        let fca1 = Linear::new(&mut params, "fca1", act, hidden[1]);
        let fc1 = Linear::new(&mut params, "fc1", hidden[1], 1);
        let bn1 = BatchNorm1d::new(&mut params, "bn1", hidden[0]);
        for l in [&fcs1, &fcs2, &fca1, &fc1] {
            torch_linear_default(&mut params, l.weight, l.bias, rng);
        }
        slot2_uniform(&mut params, fcs2.weight, -1.5e-3, 1.5e-3, rng);
        slot2_uniform(&mut params, fc1.weight, -3e-3, 3e-3, rng);
        DdpgCritic {
            params,
            fcs1,
            bn1,
            relu1: Relu::default(),
            fcs2,
            fca1,
            sum: RowBuf::default(),
            relu2: Relu::default(),
            fc1,
        }
    }
}

impl<T: Real> CriticNet<T> for DdpgCritic<T> {
    fn heads(&self) -> usize {
        1
    }
    fn forward(&mut self, obs: ArrayView2<T>, action: ArrayView2<T>, mode: Mode) {
        self.forward_q1(obs, action, mode);
    }
    fn q(&self, _head: usize) -> ArrayView2<'_, T> {
        self.fc1.output()
    }
    fn backward(&mut self, obs: ArrayView2<T>, action: ArrayView2<T>, d_q: &[ArrayView2<T>]) {
        let (values, grads) = self.params.split();
        self.fc1
            .backward(values, Some(&mut *grads), self.relu2.output(), d_q[0], true);
        self.relu2.backward(self.fc1.grad_input());
        let d_sum = self.relu2.grad_input();
        self.fca1
            .backward(values, Some(&mut *grads), action, d_sum, false);
        self.fcs2
            .backward(values, Some(&mut *grads), self.relu1.output(), d_sum, true);
        self.relu1.backward(self.fcs2.grad_input());
        self.bn1
            .backward(values, Some(&mut *grads), self.relu1.grad_input(), true);
        self.fcs1
            .backward(values, Some(grads), obs, self.bn1.grad_input(), false);
    }
    fn forward_q1(
        &mut self,
        obs: ArrayView2<T>,
        action: ArrayView2<T>,
        mode: Mode,
    ) -> ArrayView2<'_, T> {
        let values = self.params.values();
        let h = self.fcs1.forward(values, obs);
        let h = self.bn1.forward(values, h, mode);
        let h = self.relu1.forward(h);
        let xs = self.fcs2.forward(values, h);
        let xa = self.fca1.forward(values, action);
        let mut sum = self.sum.prepare(xs.nrows(), xs.ncols());
        Zip::from(&mut sum)
            .and(&xs)
            .and(&xa)
            .for_each(|o, &a, &b| *o = a + b);
        let r = self.relu2.forward(self.sum.view());
        self.fc1.forward(values, r)
    }
    fn action_grad_q1(
        &mut self,
        _obs: ArrayView2<T>,
        action: ArrayView2<T>,
        d_q: ArrayView2<T>,
    ) -> ArrayView2<'_, T> {
        let values = self.params.values();
        self.fc1
            .backward(values, None, self.relu2.output(), d_q, true);
        self.relu2.backward(self.fc1.grad_input());
        self.fca1
            .backward(values, None, action, self.relu2.grad_input(), true);
        self.fca1.grad_input()
    }
}

/// The study's configuration of each network.
pub const OBS: usize = crate::env::constants::OBS_DIM;
pub const ACT: usize = crate::env::constants::ACT_DIM;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::squashed_gaussian::noise;

    /// TD3's actor step reads the action columns of the first critic's input gradient, 4
    /// of 28 (`gemm_columns`): the bits of the whole backward's columns, at the study's sizes
    /// in f32, on every kernel, and at fewer rows than a dot product has columns.
    #[test]
    fn the_first_critics_action_gradient_is_its_whole_input_gradients_action_columns() {
        use crate::nn::kernel::{with_kernel, Kernel};
        for kernel in Kernel::supported() {
            for n in [100, 3] {
                with_kernel(kernel, || {
                    let mut rng = Pcg64::new(22, 0);
                    let mut critic = TwinCritic::<f32>::new(OBS, ACT, [400, 300], &mut rng);
                    let obs = noise(n, OBS, &mut rng).mapv(|v| v as f32);
                    let action = noise(n, ACT, &mut rng).mapv(|v| v.tanh() as f32);
                    let d_q = noise(n, 1, &mut rng).mapv(|v| v as f32);
                    critic.forward_q1(obs.view(), action.view(), Mode::Train);
                    let input = critic.input.view().to_owned();
                    let values = critic.params.values().to_vec();
                    let whole = critic
                        .q1
                        .backward(&values, None, input.view(), d_q.view(), true)
                        .unwrap()
                        .slice(s![.., OBS..])
                        .to_owned();
                    let got = critic
                        .action_grad_q1(obs.view(), action.view(), d_q.view())
                        .to_owned();
                    let bits = |a: &Array2<f32>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&got), bits(&whole), "{kernel}, {n} rows");
                });
            }
        }
    }

    /// SAC's actor step through the smaller head of each row gives the bits that running
    /// both heads backward on every row (the other head's rows zero) and summing gave, on
    /// the paper's sizes in f32 (so that the products take the paths training takes): for
    /// the rows' own smaller heads, for one head taking every row, and for one taking fewer
    /// rows than a tile has (the rank-1 path).
    #[test]
    fn each_heads_rows_alone_give_the_dense_sums_bits() {
        let mut rng = Pcg64::new(21, 0);
        let mut critic = TwinCritic::<f32>::soft_q(OBS, ACT, [256, 256], &mut rng);
        let n = 256;
        let obs = noise(n, OBS, &mut rng).mapv(|v| v as f32);
        let action = noise(n, ACT, &mut rng).mapv(|v| v.tanh() as f32);
        critic.forward(obs.view(), action.view(), Mode::Train);
        let (q1, q2) = (critic.q(0).to_owned(), critic.q(1).to_owned());
        let smaller: Vec<usize> = (0..n)
            .map(|r| usize::from(q1[[r, 0]] > q2[[r, 0]]))
            .collect();
        assert!(smaller.contains(&0) && smaller.contains(&1));
        let few: Vec<usize> = (0..n)
            .map(|r| usize::from([0, 7, 200].contains(&r)))
            .collect();
        let d_q = noise(n, 1, &mut rng).mapv(|v| v as f32);
        let input = critic.input.view().to_owned();
        let values = critic.params.values().to_vec();
        let bits = |a: &Array2<f32>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for heads in [smaller, vec![0; n], few] {
            let mut dense = [Array2::<f32>::zeros((n, 1)), Array2::<f32>::zeros((n, 1))];
            for (r, &h) in heads.iter().enumerate() {
                dense[h][[r, 0]] = d_q[[r, 0]];
            }
            // The dense way: a head backward on every row, its action columns.
            let dense_grad = |head: &mut Sequential<f32>, d: &Array2<f32>| {
                head.backward(&values, None, input.view(), d.view(), true)
                    .unwrap()
                    .slice(s![.., OBS..])
                    .to_owned()
            };
            let g1 = dense_grad(&mut critic.q1, &dense[0]);
            let g2 = dense_grad(&mut critic.q2, &dense[1]);
            let expected = &g1 + &g2;
            let got = critic.action_grad_by_head(&heads, d_q.view()).to_owned();
            assert_eq!(bits(&got), bits(&expected));
            // A head's rows are the other's zeros: +0 exactly.
            for (r, &head) in heads.iter().enumerate() {
                let other = if head == 0 { &g2 } else { &g1 };
                assert!(other.row(r).iter().all(|v| v.to_bits() == 0), "row {r}");
            }
        }
    }
}
