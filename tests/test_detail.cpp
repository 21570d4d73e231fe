// Sub-grid detail (<osgClouds/CloudDetail>, ReferenceRenderer item 10): the noise (uniform,
// periodic, spatially coherent, filtered as a GL_REPEAT texture filters it), the modulation
// (never negative, one on average, none in thick cores, faded with the pixel's footprint), and
// the optical depth of the coarse columns, which the detail moves but keeps on average.
#include "support/ReferenceRendererTestUtil.h"

#include <osgClouds/CloudDetail>

TEST(DetailNoise, IsUniformPeriodicCoherentAndFilteredAsItsTexture)
{
    const DetailNoise& noise = DetailNoise::instance();
    const int n = DetailNoise::kSize;
    const std::vector<float>& v = noise.values();
    ASSERT_EQ(v.size(), std::size_t(n) * n * n);
    // Equalised: the values are the rank centres, each once.
    std::vector<float> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    for (std::size_t r = 0; r < sorted.size(); r += 997)
        EXPECT_EQ(sorted[r], float((double(r) + 0.5) / double(sorted.size()))) << r;
    double sum = 0.0, step = 0.0;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
            {
                const std::size_t c = (std::size_t(k) * n + std::size_t(j)) * n + std::size_t(i);
                sum += v[c];
                step +=
                    std::abs(double(v[c]) -
                             double(v[(std::size_t(k) * n + std::size_t(j)) * n + std::size_t((i + 1) % n)]));
            }
    EXPECT_NEAR(sum / double(v.size()), 0.5, 1e-7);
    // Coherent, not white: neighbours differ by far less than independent uniforms (1/3).
    const double meanStep = step / double(v.size());
    EXPECT_LT(meanStep, 0.08) << meanStep;
    EXPECT_GT(meanStep, 0.005) << meanStep;

    // Texel (i, j, k) at its centre; wrap-around in every direction; linear between centres.
    const auto at = [&](int i, int j, int k)
    { return double(v[(std::size_t(k) * n + std::size_t(j)) * n + std::size_t(i)]); };
    const osg::Vec3d centre((3 + 0.5) / n, (60 + 0.5) / n, (17 + 0.5) / n);
    EXPECT_NEAR(noise.sample(centre), at(3, 60, 17), 1e-12);
    for (const osg::Vec3d& shift :
         {osg::Vec3d(1, 0, 0), osg::Vec3d(0, -1, 0), osg::Vec3d(0, 0, 7), osg::Vec3d(-3, 2, -1)})
        EXPECT_NEAR(noise.sample(centre + shift), noise.sample(centre), 1e-9);
    EXPECT_NEAR(noise.sample(centre + osg::Vec3d(0.5 / n, 0, 0)), 0.5 * (at(3, 60, 17) + at(4, 60, 17)),
                1e-12);
    // Across the tile's edge: between the last texel and the first.
    EXPECT_NEAR(noise.sample(osg::Vec3d(0.0, centre.y(), centre.z())),
                0.5 * (at(n - 1, 60, 17) + at(0, 60, 17)), 1e-12);
}

TEST(DetailNoise, TheFactorIsNeverNegativeOneOnAverageAndNoneInCores)
{
    const std::vector<float>& v = DetailNoise::instance().values();
    const double invCore = 2.0 / 0.05; // a core from 0.025 1/m
    for (double sigma : {1e-6, 0.002, 0.01, 0.02, 0.024})
        for (double strength : {0.25, 1.0})
        {
            double sum = 0.0, lowest = 1e9;
            for (float noise : v)
            {
                const double f = optics::cloudsDetailFactor(sigma, double(noise), strength, invCore);
                sum += f;
                lowest = std::min(lowest, f);
            }
            EXPECT_GE(lowest, 0.0) << sigma;
            EXPECT_NEAR(sum / double(v.size()), 1.0, 1e-6) << sigma << " " << strength;
        }
    // Thin cloud is modulated most: at the edge nearly 0 to 2, in the core not at all.
    EXPECT_NEAR(optics::cloudsDetailFactor(1e-9, 0.0, 1.0, invCore), 0.0, 1e-6);
    EXPECT_NEAR(optics::cloudsDetailFactor(1e-9, 1.0, 1.0, invCore), 2.0, 1e-6);
    for (double sigma : {0.025, 0.05, 1.0})
        EXPECT_EQ(optics::cloudsDetailFactor(sigma, 0.1, 1.0, invCore), 1.0);
    EXPECT_EQ(optics::cloudsDetailFactor(0.001, 0.1, 0.0, invCore), 1.0);
    // The fade: full below a quarter of a feature, none from a feature, monotone between.
    EXPECT_EQ(optics::cloudsDetailFade(0.0, 100.0), 1.0);
    EXPECT_EQ(optics::cloudsDetailFade(25.0, 100.0), 1.0);
    EXPECT_EQ(optics::cloudsDetailFade(100.0, 100.0), 0.0);
    EXPECT_EQ(optics::cloudsDetailFade(1e6, 100.0), 0.0);
    double previous = 1.0;
    for (double footprint = 25.0; footprint <= 100.0; footprint += 5.0)
    {
        const double f = optics::cloudsDetailFade(footprint, 100.0);
        EXPECT_LE(f, previous);
        previous = f;
    }
    // The float copy (the shader's arithmetic) agrees.
    EXPECT_NEAR(double(optics_gpu::cloudsDetailFactor(0.004f, 0.8f, 0.7f, 40.0f)),
                optics::cloudsDetailFactor(0.004, 0.8, 0.7, 40.0), 1e-6);
}

// The coarse columns' optical depth with detail at full strength, tile 640 m (features from
// 40 m) on the small cloud's 160 m cells, each column marched in 4096 steps: the median change
// within 5 %, as the issue asks, and no column changed beyond reason.
TEST(DetailNoise, TheCoarseColumnsKeepTheirOpticalDepth)
{
    osg::ref_ptr<CloudVolume> v = testscenes::smallCloudVolume();
    osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), 1.0f, kSun);
    RenderSettings coarse = settings(4096);
    RenderSettings detailed = coarse;
    detailed.detailStrength = 1.0;
    detailed.detailScale = 640.0;
    osg::ref_ptr<ReferenceRenderer> a = new ReferenceRenderer(*v, *l, coarse);
    osg::ref_ptr<ReferenceRenderer> b = new ReferenceRenderer(*v, *l, detailed);
    const VolumeGrid& g = v->getGrid();
    const osg::BoundingBoxd box = g.bounds();
    std::vector<double> changes;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            const osg::Vec3d top(g.origin.x() + (i + 0.5) * g.dx, g.origin.y() + (j + 0.5) * g.dy,
                                 box.zMax() + 10.0);
            const ViewRayResult ra = a->marchRay(top, osg::Vec3d(0, 0, -1));
            const ViewRayResult rb = b->marchRay(top, osg::Vec3d(0, 0, -1));
            const double tauA = -std::log(ra.transmittance), tauB = -std::log(rb.transmittance);
            if (tauA > 0.1 && std::isfinite(tauA) && std::isfinite(tauB))
                changes.push_back(std::abs(tauB - tauA) / tauA);
        }
    ASSERT_GT(changes.size(), 20u);
    std::sort(changes.begin(), changes.end());
    const double median = changes[changes.size() / 2], worst = changes.back();
    std::printf("[ detail   ] %zu columns: optical depth changed by %.2f %% (median), %.2f %% (largest)\n",
                changes.size(), 100.0 * median, 100.0 * worst);
    EXPECT_LE(median, 0.05);
    EXPECT_GT(worst, 0.0) << "the detail changes the columns";
}
