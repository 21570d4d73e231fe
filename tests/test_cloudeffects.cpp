// CloudEffects and CloudMode without GL: the phase conversions, the presets and their names.
#include <osgClouds/CloudEffects>
#include <osgClouds/Optics>

#include "support/TestScenes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

using namespace osgClouds;

TEST(CloudEffects, SchlickKInvertsToTheAsymmetryItCameFrom)
{
    for (double g : {-0.93, -0.5, 0.0, 1e-6, 0.3, 0.85, 0.93})
        EXPECT_NEAR(schlickGFromK(optics::schlickKFromG(g)), g, 1e-12) << g;
    // k saturates at 1 from g = 0.9381 on (k(g) clamped); out of range is clamped, never NaN.
    EXPECT_NEAR(schlickGFromK(1.0), 0.9381, 1e-4);
    EXPECT_NEAR(schlickGFromK(-1.0), -0.9381, 1e-4);
    EXPECT_TRUE(std::isfinite(schlickGFromK(2.0)));
    EXPECT_NEAR(optics::schlickKFromG(schlickGFromK(1.0)), 1.0, 1e-5);
}

TEST(CloudEffects, PhaseConversionsChangeTheLobesOnly)
{
    osg::ref_ptr<CloudVolume> v = testscenes::smallCloudVolume();
    const PhaseLobes& own = v->getLobes();
    ASSERT_EQ(own.count, 2);
    ASSERT_EQ(own.kind[0], optics::CLOUDS_PHASE_RAYLEIGH);
    ASSERT_EQ(own.kind[1], optics::CLOUDS_PHASE_SCHLICK);

    // The volume's own phase, and Rayleigh + Schlick on a volume that already has it: the same
    // volume, nothing copied.
    EXPECT_EQ(applyPhase(*v, CloudEffects::PHASE_VOLUME).get(), v.get());
    EXPECT_EQ(applyPhase(*v, CloudEffects::PHASE_RAYLEIGH_SCHLICK).get(), v.get());

    osg::ref_ptr<const CloudVolume> rayleigh = applyPhase(*v, CloudEffects::PHASE_RAYLEIGH);
    ASSERT_NE(rayleigh.get(), v.get());
    EXPECT_EQ(rayleigh->getLobes().count, 1);
    EXPECT_EQ(rayleigh->getLobes().kind[0], optics::CLOUDS_PHASE_RAYLEIGH);
    const optics::PhaseMixture m = rayleigh->phaseMixture(12, 12, 6);
    EXPECT_NEAR(optics::phaseMixture(m, 0.3), optics::phaseRayleigh(0.3), 1e-15);

    osg::ref_ptr<const CloudVolume> mie = applyPhase(*v, CloudEffects::PHASE_RAYLEIGH_MIE);
    ASSERT_EQ(mie->getLobes().count, 2);
    EXPECT_EQ(mie->getLobes().kind[0], optics::CLOUDS_PHASE_RAYLEIGH);
    EXPECT_EQ(mie->getLobes().kind[1], optics::CLOUDS_PHASE_HG);
    EXPECT_NEAR(optics::schlickKFromG(mie->getLobes().param[1]), own.param[1], 1e-12);
    EXPECT_EQ(mie->getPhaseWeights(), v->getPhaseWeights());
    // And back: HG becomes Schlick of the same k.
    osg::ref_ptr<const CloudVolume> back = applyPhase(*mie, CloudEffects::PHASE_RAYLEIGH_SCHLICK);
    EXPECT_EQ(back->getLobes().kind[1], optics::CLOUDS_PHASE_SCHLICK);
    EXPECT_NEAR(back->getLobes().param[1], own.param[1], 1e-12);

    // The medium itself is untouched.
    for (const CloudVolume* c : {rayleigh.get(), mie.get(), back.get()})
    {
        EXPECT_EQ(c->getExtinction(), v->getExtinction());
        EXPECT_EQ(c->getAlbedo(), v->getAlbedo());
        EXPECT_EQ(c->getGrid().nx, v->getGrid().nx);
    }
}

TEST(CloudEffects, PresetsAreTheTableOneModesAndTheViewPasses)
{
    osg::ref_ptr<CloudVolume> v = testscenes::smallCloudVolume();
    for (const std::string& name : CloudMode::presetNames())
    {
        CloudMode m;
        ASSERT_TRUE(CloudMode::preset(name, m)) << name;
        EXPECT_EQ(m.name, name);
        EXPECT_TRUE(m.lightModel.validate().empty()) << name;
        EXPECT_TRUE(m.renderSettings.validate().empty()) << name;
    }
    CloudMode rtrc, cvvr, paper, naive, def;
    ASSERT_TRUE(CloudMode::preset("rtrc", rtrc));
    ASSERT_TRUE(CloudMode::preset("cvvr", cvvr));
    ASSERT_TRUE(CloudMode::preset("paper", paper));
    ASSERT_TRUE(CloudMode::preset("naive", naive));
    ASSERT_TRUE(CloudMode::preset("default", def));
    EXPECT_EQ(rtrc.lightModel.mode, LightModel::FORWARD);
    EXPECT_EQ(rtrc.effects.phase, CloudEffects::PHASE_RAYLEIGH);
    EXPECT_EQ(cvvr.lightModel.mode, LightModel::FORWARD);
    EXPECT_EQ(cvvr.effects.phase, CloudEffects::PHASE_RAYLEIGH_MIE);
    EXPECT_EQ(paper.lightModel.mode, LightModel::CONE);
    EXPECT_EQ(paper.lightModel.sampler, optics::CLOUDS_SAMPLER_SCHLICK);
    EXPECT_EQ(paper.effects.phase, CloudEffects::PHASE_RAYLEIGH_SCHLICK);
    // naive: the fixed 128-step baseline.
    EXPECT_EQ(naive.renderSettings.steps, 128);
    EXPECT_EQ(naive.renderSettings.stepCells, 0.0);
    EXPECT_FALSE(naive.renderSettings.skipEmpty);
    EXPECT_EQ(naive.renderSettings.earlyExitTransmittance, 0.0);
    // default: the knobs on.
    EXPECT_TRUE(def.renderSettings.skipEmpty);
    EXPECT_GT(def.renderSettings.earlyExitTransmittance, 0.0);
    EXPECT_GT(def.renderSettings.stepCells, 0.0);
    CloudMode unknown;
    EXPECT_FALSE(CloudMode::preset("fast", unknown));
}

TEST(CloudEffects, NamesAndDescription)
{
    CloudEffects e;
    EXPECT_EQ(e.describe(), "multiple-scattering phase=volume ambient jitter in-cloud scene-depth");
    e.multipleScattering = false;
    e.jitter = false;
    e.sceneDepth = false;
    e.phase = CloudEffects::PHASE_RAYLEIGH_MIE;
    EXPECT_EQ(e.describe(), "single-scattering phase=rayleigh+mie ambient in-cloud");
    for (CloudEffects::Phase p : {CloudEffects::PHASE_VOLUME, CloudEffects::PHASE_RAYLEIGH,
                                  CloudEffects::PHASE_RAYLEIGH_MIE, CloudEffects::PHASE_RAYLEIGH_SCHLICK})
    {
        CloudEffects::Phase parsed;
        ASSERT_TRUE(CloudEffects::parsePhase(CloudEffects::phaseName(p), parsed));
        EXPECT_EQ(parsed, p);
    }
    CloudEffects::Phase parsed;
    EXPECT_FALSE(CloudEffects::parsePhase("mie", parsed));
    EXPECT_NE(e, CloudEffects());
}
