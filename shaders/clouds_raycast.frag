#version 330 compatibility
// osgClouds view pass, fragment stage: the GLSL copy of the CPU view pass. The header comment of
// <osgClouds/ReferenceRenderer> defines every step; the numbers (1.-8.) below refer to its items,
// and tests/test_glsl_raycast.cpp holds this file to ReferenceRenderer::render.
//
// Frame. Every position and direction is in the volume's local frame: world minus the density
// grid's origin, the grid's axes, metres. The grid's box is [0, size]; rays are clipped to
// [u_boxMin, u_boxMax], that box or the occupied one (1.). The host computes the eye and
// the offsets in double, so that float here only ever holds distances within the scene.
//
// Defines (#pragma import_defines; StateSet::setDefine; each combination is its own program, and
// an effect that is off is not compiled in):
//   CLOUDS_JITTER        per-pixel step offset from the jitter hash (3.) instead of 0.5.
//   CLOUDS_EARLY_EXIT    stop a ray once T < u_earlyExitTransmittance (6.).
//   CLOUDS_DETAIL        sub-grid detail (10.): the extinction times cloudsDetailFactor of the
//                        detail noise u_detailNoise at the sample, faded with the pixel's footprint.
//   CLOUDS_HAZE          aerial perspective (9.): each step's light dimmed by the air in front of
//                        it, exp(-cloudsHazeDepth(..)), and that air's haze added in u_hazeColor.
//   CLOUDS_NONUNIFORM_Z  z of both grids through their level centres (4.), for grids whose levels
//                        are not uniform; set it when either the density or the light grid is
//                        non-uniform (VolumeGrid::isUniformZ), it then applies to both.
//   CLOUDS_SKIP_EMPTY    jump over macro cells with no extinction (8.): the same samples, less work.
//   CLOUDS_SKIP_ZERO_SAMPLES  a sample with no extinction is not shaded (5.): the same image, less
//                        work; without it every sample is shaded (the naive march).
//   CLOUDS_SCENE_DEPTH   end each ray at the opaque scene (1.), read from u_sceneDepth.
//   CLOUDS_LIGHT_BLEND   for a few frames after a new light: the sun term phase I_light is
//                        mix(previous light with its sun, new light with its sun, u_lightBlend),
//                        so the lighting changes without a pop (not part of the CPU reference,
//                        which has one light). The scattered light (CLOUDS_SCATTERED), diffuse and
//                        slow to change with the sun, is the new light's at once: fading it too
//                        took a frame 1.5x the others' time (two more fetches a step; the bench's
//                        sun run, frame_ms_median_blending), against 1.3x for the direct light alone.
//   CLOUDS_SCATTERED     the light's scattered light (5c.): fluence and net flux per cell of its
//                        own grid, RGBA, and its in-scattering in every step's source.
//   CLOUDS_SEPARATE_WEIGHTS  the lobe weights in their own texture u_lobeWeights (3 or 4 lobes);
//                        without it u_medium carries the first two in B and A (one fetch a step).
//   CLOUDS_LOBE_KINDS    (a value: "ivec4(k0, k1, k2, k3)") u_lobeKind as a constant, unused lobes
//                        isotropic, so that each lobe's phase function is compiled alone. llvmpipe
//                        runs every branch of phaseLobe's kind test at every step otherwise: the
//                        scattered light's lobes cost the 400 x 400 x 50 field at 640 x 480 a
//                        tenth of its frame time (osgclouds_bench render). Without it u_lobeKind.
//
// Uniforms:
//   vec3  u_eyeLocal           the eye, local frame, metres.
//   vec3  u_sunDirection       unit direction toward the sun (LightVolume::getSunDirection).
//   vec3  u_boxMin, u_boxMax   the box rays are clipped to (1.): [0, extent of the density grid]
//                              or, with tightBounds, the occupied box (EmptySpaceGrid), metres.
//   int   u_steps              steps per ray, 1..65536: the number, or the cap with u_stepCells (2.).
//   float u_stepCells          cells per step on the ray's fastest axis (2.); 0: u_steps steps on
//                              every ray.
//   float u_ambient            isotropic sky radiance, relative to I0 = 1, >= 0 (5.).
//   sampler3D u_medium         density grid, RGBA: sigma_t (1/m), albedo, and the raw weights of
//                              lobes 0 and 1 (RG only with CLOUDS_SEPARATE_WEIGHTS).
//   sampler3D u_lobeWeights    CLOUDS_SEPARATE_WEIGHTS: density grid, lobe i's raw weight in
//                              channel i (RGB or RGBA).
//   vec4  u_lobeMask           1 for each of the volume's lobes, 0 for the rest: channels a texture
//                              does not have read as 0 (or 1 for alpha), and the mask drops them.
//   ivec4 u_lobeKind           PhaseLobes::kind (CLOUDS_PHASE_*); unused lobes any kind.
//   vec4  u_lobeParam          PhaseLobes::param (k for Schlick, g for HG).
//   vec3  u_densityCells       nx, ny, nz of the density grid, as floats.
//   vec3  u_densityInvSpacing  1/dx, 1/dy, 1/dz (z unused with CLOUDS_NONUNIFORM_Z).
//   sampler3D u_light          light grid, R: ln of the sunlight reaching each light cell
//                              (LightVolume::getLogRadiance; cloudsLightFromLog turns it back).
//   vec3  u_lightOrigin        origin of the light grid, local frame (0 for a light volume computed
//                              for this volume, up to rounding).
//   vec3  u_lightCells, u_lightInvSpacing   as for the density grid.
//   CLOUDS_NONUNIFORM_Z:
//   sampler1D u_densityZCentres, u_lightZCentres   R32F, one texel per level: the level centre
//                              origin.z + (zLevels[k] + zLevels[k+1]) / 2 in the local frame, read
//                              with texelFetch only (exact values; no filtering, no sampler state).
//   vec4  u_viewport           x, y, width, height of the viewport, pixels (CLOUDS_JITTER and
//                              CLOUDS_SCENE_DEPTH).
//   CLOUDS_JITTER:
//   uint  u_jitterSeed         RenderSettings::jitterSeed.
//   CLOUDS_SKIP_EMPTY (EmptySpaceGrid):
//   sampler3D u_skipMaxExtinction  R32F, one texel per macro cell, read with texelFetch.
//   sampler1D u_skipZBounds    R32F, the nz + 1 macro-level boundaries, local frame, texelFetch.
//   vec3  u_skipCells          macro cells nx, ny, nz, as floats.
//   vec3  u_skipCellSize       macro-cell size, metres (z: of every macro level but the last, used
//                              without CLOUDS_NONUNIFORM_Z only).
//   CLOUDS_LIGHT_BLEND:
//   sampler3D u_lightPrevious  the light drawn before the current one (same grid).
//   vec3  u_sunDirectionPrevious  its sun.
//   float u_lightBlend         the current light's share, (0, 1).
//   CLOUDS_SCATTERED:
//   sampler3D u_scattered      the scattered light's grid, RGBA, 2 nz levels: phi, Fx, Fy, Fz below,
//                              phi_1, phi_1 g_1, phi_2, phi_2 g_2 above (5c.).
//   vec3  u_scatteredOrigin, u_scatteredCells, u_scatteredInvSpacing   as for the light grid.
//   vec4  u_lobeSpreadG        each lobe's g for the spread lobes (lobeSpreadG()).
//   int   u_scatteredEvery     steps that share one fetch of it (RenderSettings).
//   sampler1D u_scatteredZCentres  CLOUDS_NONUNIFORM_Z: its level centres.
//   CLOUDS_SCENE_DEPTH:
//   sampler2D u_sceneDepth     the opaque scene's depth over this view's viewport (texel (0, 0) at
//                              the viewport's corner), copied before the clouds draw; the built-in
//                              gl_ProjectionMatrixInverse and gl_ModelViewMatrix take a depth back
//                              to a distance along the ray.
//   CLOUDS_EARLY_EXIT:
//   float u_earlyExitTransmittance   in (0, 1].
//   CLOUDS_DETAIL:
//   sampler3D u_detailNoise    DetailNoise, R32F, GL_LINEAR with GL_REPEAT on s, t and r.
//   float u_detailInvScale     1 / RenderSettings::detailScale, 1/m.
//   float u_detailStrength     RenderSettings::detailStrength, (0, 1].
//   float u_detailInvCore      2 / the volume's largest extinction, m.
//   float u_detailFeature      detailScale / 16, m: the noise's finest features.
//   float u_pixelAngle         radians a pixel subtends at this view (0: no fade).
//   CLOUDS_HAZE:
//   float u_hazeDensity        the air's extinction at local z = 0, 1/m: RenderSettings::hazeDensity
//                              times exp(-(the grid origin's world z) / hazeScaleHeight), > 0.
//   float u_hazeInvScaleHeight 1 / RenderSettings::hazeScaleHeight, 1/m (0: uniform air).
//   vec3  u_hazeColor          the haze's colour in the output's units (CloudTechnique::setHazeColor).
//
// Textures: GL_LINEAR (no mipmaps) and CLAMP_TO_EDGE on s, t and r; float formats (16F or 32F).
// Coordinates are (f + 0.5) / n from the clamped fractional cell-centre index f (4.), so the
// clamp is explicit and does not rest on the wrap mode; textureLod(.., 0) because a fetch inside
// the march's non-uniform control flow has no derivatives.
//
// Output (7.): premultiplied vec4(radiance, radiance, radiance, 1 - T), grey radiance relative to
// I0 = 1; blend with ONE, ONE_MINUS_SRC_ALPHA. A ray that misses the box gives vec4(0).
// CLOUDS_TINT (colours other than white): the sunlit and the sky part are summed apart and
// coloured, vec4(u_sunColor * sun part + u_skyColor * sky part, 1 - T); each channel is the grey
// result of a sun of that channel's irradiance (the light is linear in it). Night is
// u_sunColor = 0: the sky part only. CLOUDS_HAZE adds u_hazeColor * the haze weight (9.) to the
// colour; alpha stays 1 - T.

#pragma import_defines(CLOUDS_JITTER, CLOUDS_EARLY_EXIT, CLOUDS_HAZE, CLOUDS_DETAIL, CLOUDS_NONUNIFORM_Z, CLOUDS_SKIP_EMPTY, CLOUDS_SKIP_ZERO_SAMPLES, CLOUDS_SCENE_DEPTH, CLOUDS_SEPARATE_WEIGHTS, CLOUDS_LIGHT_BLEND, CLOUDS_TINT, CLOUDS_MS_OCTAVES, CLOUDS_SCATTERED, CLOUDS_LOBE_KINDS)

#pragma include clouds_optics.glsl
#pragma include clouds_hash.glsl

in vec3 v_localPos;
layout(location = 0) out vec4 clouds_FragColor;

uniform vec3 u_eyeLocal;
uniform vec3 u_sunDirection;
uniform vec3 u_boxMin;
uniform vec3 u_boxMax;
uniform int u_steps;
uniform float u_stepCells;
uniform float u_ambient;
#ifdef CLOUDS_MS_OCTAVES
uniform int u_msOctaves;
uniform vec3 u_msParams; // energy a, extinction b, anisotropy c
#endif

// 5b. phase I_light plus the octaves of multiple scattering.
float cloudsSunTerm(float phase, float light)
{
    float sunTerm = phase * light;
#ifdef CLOUDS_MS_OCTAVES
    vec3 abc = vec3(1.0);
    for (int o = 0; o < u_msOctaves; ++o)
    {
        abc *= u_msParams;
        sunTerm += abc.x * (abc.z * phase + (1.0 - abc.z) * CLOUDS_INV_4PI) * pow(light, abc.y);
    }
#endif
    return sunTerm;
}

#ifdef CLOUDS_TINT
uniform vec3 u_sunColor;
uniform vec3 u_skyColor;
#endif

uniform sampler3D u_medium;
uniform sampler3D u_lobeWeights;
uniform vec4 u_lobeMask;
uniform ivec4 u_lobeKind;
#ifdef CLOUDS_LOBE_KINDS
#define CLOUDS_KINDS CLOUDS_LOBE_KINDS
#else
#define CLOUDS_KINDS u_lobeKind
#endif
uniform vec4 u_lobeParam;
uniform vec3 u_densityCells;
uniform vec3 u_densityInvSpacing;

uniform sampler3D u_light;
uniform vec3 u_lightOrigin;
uniform vec3 u_lightCells;
uniform vec3 u_lightInvSpacing;

#ifdef CLOUDS_NONUNIFORM_Z
uniform sampler1D u_densityZCentres;
uniform sampler1D u_lightZCentres;
#endif
#if defined(CLOUDS_JITTER) || defined(CLOUDS_SCENE_DEPTH)
uniform vec4 u_viewport;
#endif
#ifdef CLOUDS_JITTER
uniform uint u_jitterSeed;
#endif
#ifdef CLOUDS_SKIP_EMPTY
uniform sampler3D u_skipMaxExtinction;
uniform sampler1D u_skipZBounds;
uniform vec3 u_skipCells;
uniform vec3 u_skipCellSize;
#endif
#ifdef CLOUDS_SCENE_DEPTH
uniform sampler2D u_sceneDepth;
#endif
#ifdef CLOUDS_LIGHT_BLEND
uniform sampler3D u_lightPrevious;
uniform vec3 u_sunDirectionPrevious;
uniform float u_lightBlend;
#endif
#ifdef CLOUDS_EARLY_EXIT
uniform float u_earlyExitTransmittance;
#endif
#ifdef CLOUDS_DETAIL
uniform sampler3D u_detailNoise;
uniform float u_detailInvScale;
uniform float u_detailStrength;
uniform float u_detailInvCore;
uniform float u_detailFeature;
uniform float u_pixelAngle;
#endif
#ifdef CLOUDS_HAZE
uniform float u_hazeDensity;
uniform float u_hazeInvScaleHeight;
uniform vec3 u_hazeColor;
#endif
#ifdef CLOUDS_SCATTERED
uniform sampler3D u_scattered;
uniform vec3 u_scatteredOrigin;
uniform vec3 u_scatteredCells;
uniform vec3 u_scatteredInvSpacing;
uniform vec4 u_lobeSpreadG;
uniform int u_scatteredEvery;
#ifdef CLOUDS_NONUNIFORM_Z
uniform sampler1D u_scatteredZCentres;
#endif
#ifdef CLOUDS_LIGHT_BLEND
#endif
#endif

// 1. The slab method in the local frame, t >= 0. An axis the ray is parallel to misses unless the
// eye lies within the box's closed interval on it (no division by zero, as on the CPU).
bool cloudsClipToBox(vec3 origin, vec3 dir, out float t0, out float t1)
{
    t0 = 0.0;
    t1 = 3.0e38;
    for (int a = 0; a < 3; ++a)
    {
        if (dir[a] == 0.0)
        {
            if (!(origin[a] >= u_boxMin[a] && origin[a] <= u_boxMax[a]))
                return false;
            continue;
        }
        float ta = (u_boxMin[a] - origin[a]) / dir[a];
        float tb = (u_boxMax[a] - origin[a]) / dir[a];
        t0 = max(t0, min(ta, tb));
        t1 = min(t1, max(ta, tb));
    }
    return t1 > t0;
}

#if defined(CLOUDS_NONUNIFORM_Z) || defined(CLOUDS_SKIP_EMPTY)
// 4. The fractional level index through the level centres zc_k: k + (z - zc_k) / (zc_k+1 - zc_k)
// for zc_k <= z < zc_k+1, 0 below zc_0, n - 1 at or above zc_n-1. Instead of a search per sample,
// a ray keeps the bracket [zc_k, zc_k+1] it last used and walks it up or down level by level:
// along a ray z is monotone, so a whole ray costs at most n + steps comparisons and n texel
// fetches, and the bracket found is the one a search would find (the result is the same).
struct CloudsLevelWalk
{
    int k;    // 0 <= k <= max(last - 1, 0)
    int last; // n - 1
    float lo; // zc_k
    float hi; // zc_k+1 (zc_0 when n == 1)
};

CloudsLevelWalk cloudsLevelWalkStart(sampler1D centres, float cells)
{
    CloudsLevelWalk w;
    w.k = 0;
    w.last = int(cells) - 1;
    w.lo = texelFetch(centres, 0, 0).r;
    w.hi = texelFetch(centres, min(1, w.last), 0).r;
    return w;
}

float cloudsLevelIndex(sampler1D centres, inout CloudsLevelWalk w, float z)
{
    if (w.last == 0)
        return 0.0;
    while (z >= w.hi && w.k < w.last - 1)
    {
        ++w.k;
        w.lo = w.hi;
        w.hi = texelFetch(centres, w.k + 1, 0).r;
    }
    while (z < w.lo && w.k > 0)
    {
        --w.k;
        w.hi = w.lo;
        w.lo = texelFetch(centres, w.k, 0).r;
    }
    if (z < w.lo)
        return 0.0;
    if (z >= w.hi)
        return float(w.last);
    return float(w.k) + (z - w.lo) / (w.hi - w.lo);
}
#endif

// 5. Every lobe's value at a ray's one angle (each step only weights them).
vec4 cloudsRayLobeValues(float cosTheta)
{
#ifdef CLOUDS_SEPARATE_WEIGHTS
    return phaseLobeValues(CLOUDS_KINDS, u_lobeParam, cosTheta);
#else
    // At most two lobes (the packed medium): the others have weight 0 and are left out.
    return vec4(phaseLobe(CLOUDS_KINDS[0], u_lobeParam[0], cosTheta), phaseLobe(CLOUDS_KINDS[1], u_lobeParam[1], cosTheta),
                0.0, 0.0);
#endif
}

#ifdef CLOUDS_SCATTERED
// 5c. Every lobe's value for the scattered light around cs (its grid's texture coordinates; the
// texture holds its two blocks one above the other, so each block is read within its own half and
// never filtered across), times the fluence it scatters toward the eye along -dir.
vec4 cloudsScatteredAt(sampler3D field, vec3 cs, vec3 sunDirection, vec3 dir)
{
    vec4 moments = textureLod(field, vec3(cs.xy, 0.5 * cs.z), 0.0);
    vec4 flights = textureLod(field, vec3(cs.xy, 0.5 * cs.z + 0.5), 0.0);
    return cloudsScatteredLobes(moments, flights, -sunDirection, dir, CLOUDS_KINDS, u_lobeParam, u_lobeSpreadG);
}
#endif

#ifdef CLOUDS_SKIP_EMPTY
// 8. Whether the macro cell holding p has no extinction, and where the ray eye + t dir leaves
// it. The walk over the macro-level boundaries (as the level walk over centres: its bracket is
// the macro level holding p.z, clamped to the grid) gives the cell's z faces.
bool cloudsEmptyMacroCell(vec3 p, vec3 dir, inout CloudsLevelWalk levels, out float tExit)
{
#ifdef CLOUDS_NONUNIFORM_Z
    cloudsLevelIndex(u_skipZBounds, levels, p.z);
    ivec3 m = ivec3(clamp(floor(p.xy / u_skipCellSize.xy), vec2(0.0), u_skipCells.xy - 1.0), levels.k);
    vec3 lo = vec3(vec2(m.xy) * u_skipCellSize.xy, levels.lo);
    vec3 hi = vec3(vec2(m.xy + 1) * u_skipCellSize.xy, levels.hi);
#else
    // Uniform levels: the macro levels are uniform too (u_skipCellSize.z), no walk needed.
    ivec3 m = ivec3(clamp(floor(p / u_skipCellSize), vec3(0.0), u_skipCells - 1.0));
    vec3 lo = vec3(m) * u_skipCellSize;
    vec3 hi = lo + u_skipCellSize;
#endif
    vec3 far = mix(lo, hi, greaterThan(dir, vec3(0.0)));
    tExit = 3.0e38;
    for (int a = 0; a < 3; ++a)
        if (dir[a] != 0.0)
            tExit = min(tExit, (far[a] - u_eyeLocal[a]) / dir[a]);
    return !(texelFetch(u_skipMaxExtinction, m, 0).r > 0.0);
}
#endif

#ifdef CLOUDS_SCENE_DEPTH
// 1. The distance along the ray to the opaque surface under this pixel (3e38 where the depth
// buffer holds the far plane): the depth back through the projection into eye space, then along
// the ray's eye-space direction (which also undoes a uniform scale in the model-view matrix).
float cloudsSceneDistance(vec3 dir)
{
    vec2 pixel = gl_FragCoord.xy - u_viewport.xy;
    // Clamped: a texture smaller than the viewport (one far texel where the framebuffer has no
    // depth buffer) is read at its edge, never outside.
    float depth = texelFetch(u_sceneDepth, min(ivec2(pixel), textureSize(u_sceneDepth, 0) - 1), 0).r;
    if (depth >= 1.0)
        return 3.0e38;
    vec4 ndc = vec4(pixel / u_viewport.zw * 2.0 - 1.0, depth * 2.0 - 1.0, 1.0);
    vec4 eye = gl_ProjectionMatrixInverse * ndc;
    vec3 dirEye = mat3(gl_ModelViewMatrix) * dir;
    return dot(eye.xyz / eye.w, dirEye) / dot(dirEye, dirEye);
}
#endif

void main()
{
    // 1. The ray through this pixel: the back face's interpolated point lies on it.
    vec3 dir = normalize(v_localPos - u_eyeLocal);
    float t0, t1;
    bool hit = cloudsClipToBox(u_eyeLocal, dir, t0, t1);
#ifdef CLOUDS_SCENE_DEPTH
    t1 = min(t1, cloudsSceneDistance(dir));
    hit = hit && t1 > t0;
#endif
    if (!hit)
    {
        clouds_FragColor = vec4(0.0);
        return;
    }

    // 2., 3. The step offset: the same for every step of the pixel.
    float offset = 0.5;
#ifdef CLOUDS_JITTER
    // gl_FragCoord.xy is the pixel centre (x + 0.5, y + 0.5); the hash counts rows from the top.
    uvec2 pixel = uvec2(gl_FragCoord.xy - u_viewport.xy);
    pixel.y = uint(u_viewport.w) - 1u - pixel.y;
    offset = cloudsViewJitterOffset(pixel, u_jitterSeed);
#endif

    // 5. theta = 0 when looking into the sun (no deflection), one cosine per ray.
    float cosTheta = cloudsClampCos(dot(u_sunDirection, dir));
    // Every lobe's value at the ray's one angle, once per ray; each step only weights them.
    vec4 lobeValues = cloudsRayLobeValues(cosTheta);
#ifdef CLOUDS_LIGHT_BLEND
    // The previous light came with its own sun: its phase term fades out with it.
    vec4 lobeValuesPrevious = cloudsRayLobeValues(cloudsClampCos(dot(u_sunDirectionPrevious, dir)));
#endif

#ifdef CLOUDS_NONUNIFORM_Z
    CloudsLevelWalk densityLevels = cloudsLevelWalkStart(u_densityZCentres, u_densityCells.z);
    CloudsLevelWalk lightLevels = cloudsLevelWalkStart(u_lightZCentres, u_lightCells.z);
#ifdef CLOUDS_SCATTERED
    CloudsLevelWalk scatteredLevels = cloudsLevelWalkStart(u_scatteredZCentres, u_scatteredCells.z);
#endif
#endif

#ifdef CLOUDS_SKIP_EMPTY
#ifdef CLOUDS_NONUNIFORM_Z
    CloudsLevelWalk skipLevels = cloudsLevelWalkStart(u_skipZBounds, u_skipCells.z + 1.0);
#else
    CloudsLevelWalk skipLevels; // unused: uniform macro levels need no walk
#endif
    float skipCellEnd = -1.0; // where the ray leaves the non-empty macro cell it is in
#endif

    // 2. n steps: u_steps, or one per u_stepCells cells on the ray's fastest axis, capped at
    // u_steps (u_densityInvSpacing.z is 1 / the mean level thickness, also for non-uniform levels).
    int n = u_steps;
    if (u_stepCells > 0.0)
    {
        vec3 cellsPerMetre = abs(dir) * u_densityInvSpacing;
        float want =
            ceil((t1 - t0) * max(max(cellsPerMetre.x, cellsPerMetre.y), cellsPerMetre.z) / u_stepCells - 1.0 / 256.0);
        n = want >= float(u_steps) ? u_steps : max(1, int(want));
    }
    float dt = (t1 - t0) / float(n);
    float T = 1.0;
    float radiance = 0.0;
#ifdef CLOUDS_TINT
    float radianceSky = 0.0;
#endif
#ifdef CLOUDS_HAZE
    float haze = 0.0; // 9.
#endif
    // 4. The texture coordinates (f + 0.5) / n with f = clamp(p / spacing - 0.5, 0, n - 1) are
    // clamp(p / (spacing n), 0.5 / n, 1 - 0.5 / n), linear in t along the ray: a + b t, clamped.
    vec3 densityScale = u_densityInvSpacing / u_densityCells;
    vec3 densityA = u_eyeLocal * densityScale, densityB = dir * densityScale;
    vec3 densityLo = 0.5 / u_densityCells, densityHi = 1.0 - densityLo;
    vec3 lightScale = u_lightInvSpacing / u_lightCells;
    vec3 lightA = (u_eyeLocal - u_lightOrigin) * lightScale, lightB = dir * lightScale;
    vec3 lightLo = 0.5 / u_lightCells, lightHi = 1.0 - lightLo;
#ifdef CLOUDS_SCATTERED
    vec3 scatteredScale = u_scatteredInvSpacing / u_scatteredCells;
    vec3 scatteredA = (u_eyeLocal - u_scatteredOrigin) * scatteredScale, scatteredB = dir * scatteredScale;
    vec3 scatteredLo = 0.5 / u_scatteredCells, scatteredHi = 1.0 - scatteredLo;
    int scatteredNext = 0; // 5c. the hold's end
    vec4 heldValues = vec4(0.0);
#endif
    for (int i = 0; i < n;)
    {
        // 2. The sample point from i directly, never by accumulating dt.
        float t = t0 + (float(i) + offset) * dt;
        vec3 p = u_eyeLocal + dir * t;
#ifdef CLOUDS_SKIP_EMPTY
        // 8. On entering a macro cell: an empty one is jumped to the first step beyond it; in a
        // non-empty one the steps go on unchecked until the ray leaves it.
        if (t >= skipCellEnd)
        {
            if (cloudsEmptyMacroCell(p, dir, skipLevels, skipCellEnd))
            {
                float next = ceil((skipCellEnd - t0) / dt - offset);
                i = next >= float(n) ? n : max(i + 1, int(next));
                continue;
            }
        }
#endif
        int stepIndex = i;
        ++i;
        vec3 cd = clamp(densityA + densityB * t, densityLo, densityHi);
#ifdef CLOUDS_NONUNIFORM_Z
        cd.z = (cloudsLevelIndex(u_densityZCentres, densityLevels, p.z) + 0.5) / u_densityCells.z;
#endif
        vec4 medium = textureLod(u_medium, cd, 0.0);
        float sigma = medium.r;
#ifdef CLOUDS_DETAIL
        // 10. The detail noise on the coarse extinction, faded by the pixel's footprint.
        if (sigma > 0.0)
        {
            float fade = u_pixelAngle > 0.0 ? cloudsDetailFade(t * u_pixelAngle, u_detailFeature) : 1.0;
            float noise = textureLod(u_detailNoise, p * u_detailInvScale, 0.0).r;
            sigma *= cloudsDetailFactor(sigma, noise, u_detailStrength * fade, u_detailInvCore);
        }
#endif
#ifdef CLOUDS_SKIP_ZERO_SAMPLES
        // A step with no extinction changes nothing (Ts = 1): its shading is skipped.
        if (!(sigma > 0.0))
            continue;
#endif
        float Ts = exp(-sigma * dt);

#ifdef CLOUDS_SEPARATE_WEIGHTS
        vec4 beta = textureLod(u_lobeWeights, cd, 0.0) * u_lobeMask;
#else
        vec4 beta = vec4(medium.ba, 0.0, 0.0) * u_lobeMask;
#endif
        float phase = phaseMixtureOfValues(beta, lobeValues);

        vec3 cl = clamp(lightA + lightB * t, lightLo, lightHi);
#ifdef CLOUDS_NONUNIFORM_Z
        cl.z = (cloudsLevelIndex(u_lightZCentres, lightLevels, p.z - u_lightOrigin.z) + 0.5) / u_lightCells.z;
#endif
        float light = cloudsLightFromLog(textureLod(u_light, cl, 0.0).r);
        float sunTerm = cloudsSunTerm(phase, light);
#ifdef CLOUDS_LIGHT_BLEND
        // The frames after a new light: the previous one (same grid, its own sun) fades out.
        float previous = cloudsSunTerm(phaseMixtureOfValues(beta, lobeValuesPrevious),
                                       cloudsLightFromLog(textureLod(u_lightPrevious, cl, 0.0).r));
        sunTerm = mix(previous, sunTerm, u_lightBlend);
#endif
#ifdef CLOUDS_SCATTERED
        // 5c. One fetch for scatteredEvery steps, at shaded steps only (as on the CPU, which
        // shades no step without extinction).
        if (sigma > 0.0 && stepIndex >= scatteredNext)
        {
            vec3 cs = clamp(scatteredA + scatteredB * t, scatteredLo, scatteredHi);
#ifdef CLOUDS_NONUNIFORM_Z
            cs.z = (cloudsLevelIndex(u_scatteredZCentres, scatteredLevels, p.z - u_scatteredOrigin.z) + 0.5) /
                   u_scatteredCells.z;
#endif
            heldValues = cloudsScatteredAt(u_scattered, cs, u_sunDirection, dir);
            scatteredNext = stepIndex + u_scatteredEvery;
        }
        sunTerm += phaseMixtureOfValues(beta, heldValues);
#endif

        // 5. S = albedo (phase I_light + ambient); 1 - Ts as such (GLSL has no expm1).
        float coverage = T * (1.0 - Ts);
#ifdef CLOUDS_HAZE
        // 9. The air in front of the sample dims its light and adds its own haze.
        float air = exp(-cloudsHazeDepth(u_hazeDensity, u_hazeInvScaleHeight, u_eyeLocal.z, p.z, t));
        haze += coverage * (1.0 - air);
        coverage *= air;
#endif
#ifdef CLOUDS_TINT
        float w = coverage * medium.g;
        radiance += w * sunTerm;
        radianceSky += w * u_ambient;
#else
        float S = medium.g * (sunTerm + u_ambient);
        radiance += coverage * S;
#endif
        T *= Ts;
#ifdef CLOUDS_EARLY_EXIT
        // 6.
        if (T < u_earlyExitTransmittance)
            break;
#endif
    }

    // 7.
#ifdef CLOUDS_TINT
    vec3 color = u_sunColor * radiance + u_skyColor * radianceSky;
#else
    vec3 color = vec3(radiance);
#endif
#ifdef CLOUDS_HAZE
    color += u_hazeColor * haze;
#endif
    clouds_FragColor = vec4(color, 1.0 - T);
}
