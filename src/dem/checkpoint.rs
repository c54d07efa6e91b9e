//! Checkpoint/restart: the complete [`World`] state — particles, box offset, contact law, neighbour list with
//! every contact's history and first-touch record, clock, RNG state and counters — in a little-endian binary
//! format with every `f64` stored as its bit pattern (the particles' surface liquid and each contact's bridge
//! state and volume included; format 3 stores the contact sub-models through serde), so a restored world continues bit-identically (LIGGGHTS
//! and LAMMPS granular styles "will not restart exactly", anchors.md A1–A2).
use super::boundary::LeesEdwardsBox;
use super::contact::{
    BridgeModel, ContactHistory, ContactModel, DampingModel, MaterialLaw, NormalModel, PairCoefficients,
    RestitutionCorrelation, RollingModel, TangentialModel,
};
use super::contacts::Contact;
use super::error::DemError;
use super::neighbor::NeighborList;
use super::particles::Particles;
use super::rng::Rng;
use super::vec3::Vec3;
use super::world::{StepTally, World};

const MAGIC: &[u8; 8] = b"GFDEMCK3";

#[derive(Default)]
struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    fn v3(&mut self, v: Vec3) {
        self.f64(v.x);
        self.f64(v.y);
        self.f64(v.z);
    }
    fn f64s(&mut self, xs: &[f64]) {
        self.u64(xs.len() as u64);
        xs.iter().for_each(|&x| self.f64(x));
    }
    fn u64s(&mut self, xs: impl ExactSizeIterator<Item = u64>) {
        self.u64(xs.len() as u64);
        xs.for_each(|x| self.u64(x));
    }
    fn v3s(&mut self, xs: &[Vec3]) {
        self.u64(xs.len() as u64);
        xs.iter().for_each(|&v| self.v3(v));
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

fn bad(problem: impl Into<String>) -> DemError {
    DemError::Checkpoint {
        problem: problem.into(),
    }
}

impl Reader<'_> {
    fn u64(&mut self) -> Result<u64, DemError> {
        let s = self
            .b
            .get(self.at..self.at + 8)
            .ok_or_else(|| bad(format!("truncated at byte {}", self.at)))?;
        self.at += 8;
        Ok(u64::from_le_bytes(s.try_into().map_err(|_| bad("truncated"))?))
    }
    fn f64(&mut self) -> Result<f64, DemError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn take(&mut self, n: usize) -> Result<&[u8], DemError> {
        let s = self
            .b
            .get(self.at..self.at + n)
            .ok_or_else(|| bad(format!("truncated at byte {}", self.at)))?;
        self.at += n;
        Ok(s)
    }
    fn v3(&mut self) -> Result<Vec3, DemError> {
        Ok(Vec3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn len(&mut self, expect: Option<usize>) -> Result<usize, DemError> {
        let n = self.u64()? as usize;
        if n > self.b.len() {
            return Err(bad(format!("implausible length {n}")));
        }
        match expect {
            Some(e) if e != n => Err(bad(format!("array length {n}, expected {e}"))),
            _ => Ok(n),
        }
    }
    fn f64s(&mut self, expect: Option<usize>) -> Result<Vec<f64>, DemError> {
        let n = self.len(expect)?;
        (0..n).map(|_| self.f64()).collect()
    }
    fn u64s(&mut self, expect: Option<usize>) -> Result<Vec<u64>, DemError> {
        let n = self.len(expect)?;
        (0..n).map(|_| self.u64()).collect()
    }
    fn u32s(&mut self, expect: Option<usize>) -> Result<Vec<u32>, DemError> {
        self.u64s(expect)?
            .into_iter()
            .map(|x| u32::try_from(x).map_err(|_| bad("u32 out of range")))
            .collect()
    }
    fn v3s(&mut self, expect: Option<usize>) -> Result<Vec<Vec3>, DemError> {
        let n = self.len(expect)?;
        (0..n).map(|_| self.v3()).collect()
    }
}

/// The contact law's sub-model choices and parameters, encoded through their serde representation (the same as in
/// pipeline files), so a new sub-model variant needs no checkpoint code. serde_json writes every `f64` in its
/// shortest round-trip form, so the parameters are restored bit for bit.
#[derive(serde::Serialize, serde::Deserialize)]
struct ModelBlock {
    normal: NormalModel,
    damping: DampingModel,
    tangential: TangentialModel,
    rolling: RollingModel,
    bridge: BridgeModel,
    restitution_correlation: RestitutionCorrelation,
}

fn write_model(w: &mut Writer, m: &ContactModel, correlation: RestitutionCorrelation) {
    let block = ModelBlock {
        normal: m.normal,
        damping: m.damping,
        tangential: m.tangential,
        rolling: m.rolling,
        bridge: m.bridge,
        restitution_correlation: correlation,
    };
    let json = serde_json::to_vec(&block).expect("contact sub-models serialise");
    w.u64(json.len() as u64);
    w.0.extend_from_slice(&json);
}

fn read_model(r: &mut Reader) -> Result<(ContactModel, RestitutionCorrelation), DemError> {
    let n = r.len(None)?;
    let bytes = r.take(n)?;
    let b: ModelBlock = serde_json::from_slice(bytes).map_err(|e| bad(format!("contact model: {e}")))?;
    let model = ContactModel::try_new(b.normal, b.damping, b.tangential, b.rolling)?.with_bridge(b.bridge);
    Ok((model, b.restitution_correlation))
}

fn write_contact(w: &mut Writer, c: &Contact) {
    let k = &c.coeffs;
    for x in [
        k.y_eff,
        k.g_eff,
        k.r_eff,
        k.m_eff,
        k.restitution,
        k.friction,
        k.k_linear,
    ] {
        w.f64(x);
    }
    w.v3(c.history.tangential);
    for x in [
        c.t_first,
        c.v_n_first,
        c.v_t_first,
        c.liquid_i,
        c.liquid_j,
        c.axial_position,
        c.max_overlap,
        c.max_force_n,
    ] {
        w.f64(x);
    }
    w.u64(c.history.bridge_formed as u64);
    w.f64(c.history.bridge_volume);
}

fn read_contact(r: &mut Reader) -> Result<Contact, DemError> {
    let coeffs = PairCoefficients {
        y_eff: r.f64()?,
        g_eff: r.f64()?,
        r_eff: r.f64()?,
        m_eff: r.f64()?,
        restitution: r.f64()?,
        friction: r.f64()?,
        k_linear: r.f64()?,
    };
    // Field order of `write_contact`: the tangential spring, the first-touch record, then the bridge state.
    let tangential = r.v3()?;
    let mut c = Contact {
        coeffs,
        history: ContactHistory::default(),
        t_first: r.f64()?,
        v_n_first: r.f64()?,
        v_t_first: r.f64()?,
        liquid_i: r.f64()?,
        liquid_j: r.f64()?,
        axial_position: r.f64()?,
        max_overlap: r.f64()?,
        max_force_n: r.f64()?,
    };
    c.history = ContactHistory {
        tangential,
        bridge_formed: r.u64()? != 0,
        bridge_volume: r.f64()?,
        // Remade from the radii and Δt on the bridge's next step.
        bridge_terms: Default::default(),
    };
    Ok(c)
}

impl World {
    /// Serialises the full state.
    pub fn checkpoint(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.0.extend_from_slice(MAGIC);
        let p = &self.particles;
        w.u64s(p.id.iter().copied());
        w.f64s(&p.radius);
        w.f64s(&p.inv_mass);
        w.f64s(&p.inv_inertia);
        w.f64s(&p.liquid);
        w.f64s(&p.porosity);
        w.f64s(&p.youngs);
        w.u64s(p.size_class.iter().map(|&c| c as u64));
        w.u64s(p.porosity_class.iter().map(|&c| c as u64));
        for v in [&p.x, &p.v, &p.omega, &p.force, &p.torque] {
            w.v3s(v);
        }
        w.v3(self.bx.length);
        w.f64(self.bx.shear_rate);
        w.f64(self.bx.offset);
        write_model(&mut w, &self.model, self.law.restitution_correlation);
        let l = &self.law;
        for x in [l.poisson, l.restitution_dry, l.friction, l.characteristic_velocity] {
            w.f64(x);
        }
        let nl = &self.neighbors;
        w.u64(nl.pairs.len() as u64);
        for (pair, slot) in nl.pairs.iter().zip(&nl.slots) {
            w.u64(((pair[0] as u64) << 32) | pair[1] as u64);
            match slot {
                Some(c) => {
                    w.u64(1);
                    write_contact(&mut w, c);
                }
                None => w.u64(0),
            }
        }
        w.v3s(&nl.disp);
        for x in [nl.since_build, nl.skin, nl.range] {
            w.f64(x);
        }
        w.u64(nl.builds);
        w.v3(self.gravity);
        w.f64(self.dt);
        w.f64(self.time);
        w.u64(self.step);
        self.rng.state().iter().for_each(|&s| w.u64(s));
        w.u64(self.ended_contacts);
        w.u64(self.tally.contacts);
        self.tally.contact_virial.iter().for_each(|&x| w.f64(x));
        w.f64(self.tally.elastic_energy);
        w.0
    }

    /// Restores a world written by [`World::checkpoint`].
    pub fn restore(bytes: &[u8]) -> Result<World, DemError> {
        if bytes.get(..8) != Some(MAGIC.as_slice()) {
            return Err(bad("not a granflow DEM checkpoint (bad magic)"));
        }
        let mut r = Reader { b: bytes, at: 8 };
        let id = r.u64s(None)?;
        let n = Some(id.len());
        let mut p = Particles {
            id,
            radius: r.f64s(n)?,
            inv_mass: r.f64s(n)?,
            inv_inertia: r.f64s(n)?,
            liquid: r.f64s(n)?,
            porosity: r.f64s(n)?,
            youngs: r.f64s(n)?,
            size_class: r.u32s(n)?,
            porosity_class: r.u32s(n)?,
            ..Default::default()
        };
        p.x = r.v3s(n)?;
        p.v = r.v3s(n)?;
        p.omega = r.v3s(n)?;
        p.force = r.v3s(n)?;
        p.torque = r.v3s(n)?;
        let bx = LeesEdwardsBox {
            length: r.v3()?,
            shear_rate: r.f64()?,
            offset: r.f64()?,
        };
        let (model, restitution_correlation) = read_model(&mut r)?;
        let (poisson, restitution_dry, friction, characteristic_velocity) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
        let law = MaterialLaw {
            poisson,
            restitution_dry,
            friction,
            characteristic_velocity,
            restitution_correlation,
        };
        let npairs = r.len(None)?;
        let mut pairs = Vec::with_capacity(npairs);
        let mut slots = Vec::with_capacity(npairs);
        for _ in 0..npairs {
            let key = r.u64()?;
            let pair = [(key >> 32) as u32, key as u32];
            if pair[0] as usize >= p.len() || pair[1] as usize >= p.len() {
                return Err(bad(format!("pair {pair:?} refers to a missing particle")));
            }
            pairs.push(pair);
            slots.push(match r.u64()? {
                0 => None,
                1 => Some(read_contact(&mut r)?),
                k => return Err(bad(format!("bad slot tag {k}"))),
            });
        }
        let neighbors = NeighborList {
            pairs,
            slots,
            disp: r.v3s(n)?,
            since_build: r.f64()?,
            skin: r.f64()?,
            range: r.f64()?,
            builds: r.u64()?,
        };
        let gravity = r.v3()?;
        let clock = (r.f64()?, r.f64()?, r.u64()?);
        let rng = Rng::from_state([r.u64()?, r.u64()?, r.u64()?, r.u64()?]);
        let ended = r.u64()?;
        let contacts = r.u64()?;
        let mut contact_virial = [0.0; 9];
        for x in contact_virial.iter_mut() {
            *x = r.f64()?;
        }
        let tally = StepTally {
            contacts,
            contact_virial,
            elastic_energy: r.f64()?,
        };
        if r.at != bytes.len() {
            return Err(bad(format!("{} trailing bytes", bytes.len() - r.at)));
        }
        let mut w = World::from_parts(p, bx, model, law, neighbors, clock, rng, ended, tally);
        w.gravity = gravity;
        Ok(w)
    }
}
